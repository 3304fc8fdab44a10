#!/usr/bin/env bash
# Trains the shipped embedded embedder (wordrobe_lite/assets/embedder_default.pt) from scratch, seed 0: the default
# EmbedderConfig preset (19 categories x 24 procedural garments, 6 textured photos + 3 sketches each, ~4100 renders
# with 3 captions each; 1500 LiT steps of 128 garments, image tower against the locked all-MiniLM-L6-v2), export
# to fp16, and the committed evaluation on 76 held-out garments: results/embedder_default.{md,json}.
# The shipped file was made with RUN=runs/embedder_default THREADS=1 (5.5 min of rendering, 37 min of steps
# on one niced thread beside two other jobs); the same seed gives the same data, and the same weights at the same
# thread count.
# Re-running resumes every step (the rendered data is cached in $RUN/data).
#
#     bash experiments/train_embedder.sh            # from the repository root, inside the venv
set -euo pipefail
RUN=${RUN:-runs/embedder_default}
THREADS=${THREADS:-2}
if [ -f "$RUN/checkpoint.pt" ]; then RESUME=--resume; else RESUME=; fi
wordrobe train embedder --out "$RUN" --preset default --seed 0 --threads "$THREADS" $RESUME
python -c "from wordrobe_lite.text.embedders.minilm_lit import export_asset; export_asset('$RUN')"
wordrobe evaluate embedder pretrained --data "$RUN/data" --threads "$THREADS" --no-progress \
  --json results/embedder_default.json --md results/embedder_default.md

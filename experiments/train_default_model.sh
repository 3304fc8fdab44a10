#!/usr/bin/env bash
# Trains the shipped default latent space (wordrobe_lite/assets/latent_default.pt) from scratch, seed 0:
# the default DataConfig preset with 32 garments per category (608 garments, 2.9 GB, ~15 min; the 312 training
# garments of the 12 seen categories are what makes the codes generalise), the default LatentConfig preset in fp32
# (about 50 minutes with THREADS=2 on the 2-core CPU this package was built on, a 2 GHz Xeon without bf16
# matrix units, where bf16 autocast is 2x slower: `python bench/train.py`), export to fp16, and the
# committed evaluation (results/latent_default_{unseen,seen}.json).  Re-running resumes every step.
#
#     bash experiments/train_default_model.sh            # from the repository root, inside the venv
set -euo pipefail
DATA=${DATA:-data/default32}
RUN=${RUN:-runs/latent_default}
THREADS=${THREADS:-2}
wordrobe data make --out "$DATA" --per-category 32 --seed 0 --preset default --workers 1
if [ -f "$RUN/checkpoint.pt" ]; then RESUME=--resume; else RESUME=; fi
wordrobe train latent --data "$DATA" --out "$RUN" --preset default --seed 0 --threads "$THREADS" $RESUME
python -c "from wordrobe_lite.latent.checkpoint import export_asset; export_asset('$RUN')"
pids=()
for split in unseen seen; do  # both splits at once, one thread each
  wordrobe evaluate latent wordrobe_lite/assets/latent_default.pt --data "$DATA" --split "$split" \
    --per-category 1 --resolution 64 --pairs 4 --samples 10000 --seed 0 --threads 1 \
    --json "results/latent_default_$split.json" &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid"; done  # fails if either evaluation failed

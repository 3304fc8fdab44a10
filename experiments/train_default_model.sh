#!/usr/bin/env bash
# Trains the shipped default latent space (wordrobe_lite/assets/latent_default.pt) from scratch, seed 0:
# the default dataset (8 garments per category, DataConfig.default()), the default LatentConfig preset with
# bf16 autocast on one CPU thread (about 70 min on the CPU this package was built on), export to fp16, and the
# committed evaluation (results/latent_default_{unseen,seen}.json).  Re-running resumes every step.
#
#     bash experiments/train_default_model.sh            # from the repository root, inside the venv
set -euo pipefail
DATA=${DATA:-data/default}
RUN=${RUN:-runs/latent_default}
THREADS=${THREADS:-1}
wordrobe data make --out "$DATA" --per-category 8 --seed 0 --preset default --workers 1
if [ -f "$RUN/checkpoint.pt" ]; then RESUME=--resume; else RESUME=; fi
wordrobe train latent --data "$DATA" --out "$RUN" --preset default --seed 0 --bf16 --threads "$THREADS" $RESUME
python -c "from wordrobe_lite.latent import export_asset; export_asset('$RUN')"
for split in unseen seen; do
  wordrobe evaluate latent "$RUN" --data "$DATA" --split "$split" --json "results/latent_default_$split.json" \
    --threads "$THREADS"
done

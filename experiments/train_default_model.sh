#!/usr/bin/env bash
# Trains the shipped default latent space (wordrobe_lite/assets/latent_default.pt) from scratch, seed 0:
# the default dataset (8 garments per category, DataConfig.default()), the default LatentConfig preset with
# bf16 autocast on one CPU thread (about an hour on the 2-core CPU this package was built on), export to fp16, and the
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
  wordrobe evaluate latent wordrobe_lite/assets/latent_default.pt --data "$DATA" --split "$split" \
    --per-category 1 --resolution 96 --pairs 4 --samples 10000 --bf16 --seed 0 --threads "$THREADS" \
    --json "results/latent_default_$split.json"
done

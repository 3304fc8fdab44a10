#!/usr/bin/env bash
# Re-derives the shipped edit directions wordrobe_lite/assets/edit_directions.npz from the SHIPPED latent model
# (wordrobe_lite/assets/latent_default.pt): 24 procedural garments per category (the mapping's training garments,
# garment_seed(0, category, i)) plus 12 sleeve/hood twins per part pair and side, encoded as the mapping's latents
# (mean of 4 point sets), directions fitted and the part and ease steps calibrated on decoded bank garments
# (calibrate_parts, calibrate_ease in wordrobe_lite/latent/directions.py); seed 0.  About 7 minutes on one thread.
# Run it again whenever the latent model is replaced: directions fitted on another latent model refuse to load,
# and say to run this script.
#
#     bash experiments/train_directions.sh     # from the repository root, inside the venv
#     python experiments/edit_eval.py          # then the evaluation (results/text_editing.md)
set -euo pipefail
THREADS=${THREADS:-1}
wordrobe train directions --latent pretrained --out wordrobe_lite/assets/edit_directions.npz --seed 0 \
  --threads "$THREADS"

#!/usr/bin/env bash
# Re-derives the shipped mapping wordrobe_lite/assets/mapping_default.pt from the SHIPPED latent model
# (wordrobe_lite/assets/latent_default.pt) and the shipped embedder (wordrobe_lite/assets/embedder_default.pt):
# WordRobe §3.2's weakly supervised MLP_map, default MappingConfig preset, seed 0: 19 categories x (80 + 4)
# procedural garments (the garments of `wordrobe data make --seed 0`), 4 renders each from random views, textured
# from the template prompt "a garment made of {MATERIAL}, with {COLOR} colors"; L1 loss, 2000 AdamW steps of 256.
# Measured on a 2-core Xeon, one niced thread beside a training job: 14 min of rendering (first run only), under a
# minute of embedding + encoding, about 25 s of training.
# The exported file also holds the retrieval prior's bank (the training garments' latents and caption embeddings,
# wordrobe_lite/text/prior.py) that `wordrobe generate` maps prompts through by default.
# Run it again whenever the latent model (or the embedder) is replaced: a mapping trained against another latent
# model refuses to load, and says to run this script.
#
# The run folder is named after the two assets' SHA-256, so a stale run is never resumed against a new model; an
# interrupted run resumes exactly.  The renders are cached in $WORDROBE_CACHE/mapping_pairs/ (they depend on
# neither model), so after a latent retraining only the latents are recomputed (seconds) before training.
#
#     bash experiments/train_mapping.sh                   # from the repository root, inside the venv
#     SUPERVISION=text bash experiments/train_mapping.sh  # the text-supervised variant instead (beyond the paper)
set -euo pipefail
THREADS=${THREADS:-2}
SUPERVISION=${SUPERVISION:-weak}
KEY=$(cat wordrobe_lite/assets/latent_default.pt wordrobe_lite/assets/embedder_default.pt | sha256sum | cut -c1-12)
RUN=${RUN:-runs/mapping_default/${SUPERVISION}-${KEY}}
if [ -f "$RUN/checkpoint.pt" ]; then RESUME=--resume; else RESUME=; fi
wordrobe train mapping --latent pretrained --out "$RUN" --preset default --loss l1 --supervision "$SUPERVISION" \
  --seed 0 --threads "$THREADS" $RESUME --export wordrobe_lite/assets/mapping_default.pt
wordrobe text2garment "a sleeveless knee-length dress" --out "$RUN/example" --overwrite --threads "$THREADS"

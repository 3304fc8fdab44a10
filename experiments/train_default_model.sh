#!/usr/bin/env bash
# Trains the shipped default latent space (wordrobe_lite/assets/latent_default.pt) from scratch, seed 0:
# the default DataConfig preset with 32 garments per category (608 garments, 2.8 GB, ~8 min with 2 workers; the
# 312 training garments of the 12 seen categories), the default LatentConfig preset (grid decoder, hard negatives,
# L_latent over a code queue, L_consist, 60 + 6 epochs: ~2600 steps, about 35-50 minutes on a 2-core 2 GHz Xeon), the
# cycle stage on the exported fp16 model (CycleConfig.default(): analogy garments, 1600 steps), a second cycle
# round that adds a residual MLP head to the encoder (--head 256) and the part twins (--twins --contrast 0.5), and the
# committed evaluations at MeshUDF resolution 128: results/latent_default_{unseen,seen}.json (4 test garments per
# category) and results/latent_default_real.json (the real garments of ../shared/real_garments, when present).
# Re-running resumes every step.  Why this recipe: results/latent_diagnosis.md.
#
#     bash experiments/train_default_model.sh            # from the repository root, inside the venv
set -euo pipefail
DATA=${DATA:-data/default32}
RUN=${RUN:-runs/latent_default}
THREADS=${THREADS:-2}
wordrobe data make --out "$DATA" --per-category 32 --seed 0 --preset default --workers "$THREADS"
if [ -f "$RUN/checkpoint.pt" ]; then RESUME=--resume; else RESUME=; fi
wordrobe train latent --data "$DATA" --out "$RUN" --preset default --seed 0 --threads "$THREADS" $RESUME
# the cycle stage (wordrobe_lite/latent/cycle.py): the encoder alone fine-tuned, decoders frozen, to invert decoded
# analogy garments z_i + z_j - z_k (~12 min of decoding + ~25 min of fine-tuning on one core)
if [ -f "$RUN/cycle/checkpoint.pt" ]; then CRESUME=--resume; else CRESUME=; fi
wordrobe train cycle --model "$RUN" --data "$DATA" --out "$RUN/cycle" --preset default --seed 0 --threads "$THREADS" $CRESUME
# a second cycle round that first gives the encoder a residual MLP head (width 256; DGCNNEncoder's readout is a max
# of ONE linear map per code dimension): the same kind of analogy garments, now of the round-one codes, and the
# training garments' part twins (--twins: each jacket with a hood, each hooded jacket without, each tee without
# sleeves, ...; --contrast 0.5: half of a paired garment's queries where its twin differs) (~1 min of twins, ~13 min of
# decoding + ~20 min of fine-tuning on 2 cores; why: results/latent_diagnosis.md); its model.pt ships
if [ -f "$RUN/cycle_head/checkpoint.pt" ]; then HRESUME=--resume; else HRESUME=; fi
wordrobe train cycle --model "$RUN/cycle/model.pt" --data "$DATA" --out "$RUN/cycle_head" --preset default --head 256 \
  --twins --contrast 0.5 --seed 0 --threads "$THREADS" $HRESUME
cp "$RUN/cycle_head/model.pt" wordrobe_lite/assets/latent_default.pt
pids=()
for split in unseen seen; do  # both splits at once, one thread each
  wordrobe evaluate latent wordrobe_lite/assets/latent_default.pt --data "$DATA" --split "$split" \
    --per-category 4 --resolution 128 --pairs 4 --samples 10000 --seed 0 --threads 1 \
    --json "results/latent_default_$split.json" &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid"; done  # fails if either evaluation failed
if [ -d ../shared/real_garments ]; then
  python experiments/evaluate_real.py --model pretrained --resolution 128 --threads "$THREADS"
fi

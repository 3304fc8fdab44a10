"""Benchmark of `wordrobe reconstruct`'s steps on this CPU, every number measured in this one run.

    python bench/reconstruct.py [--threads 2] [--mesh ../shared/real_garments/mh_male_tshirt.obj] [--resolution 128]

Prints, for one garment mesh and the shipped model (or ``--model``): loading the model, preparing the mesh, the
encoder's code (16 point sets), the code fit of the CLI's default (`latent.fit.FIT_STEPS` steps with the similarity
alignment, its surface check included; and without the alignment, ``--align none``), MeshUDF decoding and the
finish (`meshing.cleanup.finish_garment`), each the best of ``--repeats`` runs, then the two paths' totals: the
encoder alone (``--refine 0``) and the default fitted path, and their ratio.
"""
from __future__ import annotations

import argparse
import time


def _best(fn, repeats: int):
    out, value = [], None
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        value = fn()
        out.append(time.perf_counter() - t)
    return min(out), value


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--mesh", default="../shared/real_garments/mh_male_tshirt.obj")
    ap.add_argument("--model", default="pretrained")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    from wordrobe_lite.garments.io import prepare_mesh
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.fit import FIT_STEPS, fit_code
    from wordrobe_lite.meshing.cleanup import finish_garment, reconstruction_max_hole

    load = (lambda: LatentSpace.pretrained()) if args.model == "pretrained" else (lambda: LatentSpace.load(args.model))
    t_load, space = _best(load, 1)
    t_prep, (mesh, _, _) = _best(lambda: prepare_mesh(args.mesh), args.repeats)
    t_enc, z = _best(lambda: space.encode(mesh), args.repeats)
    t_plain, _ = _best(lambda: fit_code(space, mesh, steps=FIT_STEPS), args.repeats)
    t_fit, fit = _best(lambda: fit_code(space, mesh, steps=FIT_STEPS, align=True), args.repeats)
    t_dec, rec = _best(lambda: space.decode(fit.code, resolution=args.resolution), args.repeats)
    t_fin, _ = _best(lambda: finish_garment(rec, max_hole=reconstruction_max_hole(mesh)), args.repeats)
    print(f"torch {torch.__version__}, {args.threads} thread(s); {args.mesh}; decoder {space.config.decoder}")
    print(f"  load the model     {t_load:6.2f} s")
    print(f"  prepare the mesh   {t_prep:6.2f} s")
    print(f"  encode             {t_enc:6.2f} s")
    print(f"  fit ({FIT_STEPS} steps)     {t_fit:6.2f} s  with the alignment (kept the {fit.check.get('kept', 'start')} "
          f"code); {t_plain:.2f} s without")
    print(f"  decode at {args.resolution}^3     {t_dec:6.2f} s  ({len(rec.faces)} faces)")
    print(f"  finish             {t_fin:6.2f} s")
    enc_only = t_prep + t_enc + t_dec + t_fin
    fitted = t_prep + t_fit + t_dec + t_fin  # the fit starts with the encoder's code
    print(f"  --refine 0 (encoder alone): {enc_only:.2f} s; default (fitted): {fitted:.2f} s; "
          f"ratio {fitted / enc_only:.2f}x (plus {t_load:.2f} s of loading per command)")


if __name__ == "__main__":
    main()

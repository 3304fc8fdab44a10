"""Text, sketches and images in one embedding space (notebook 03).

* `embedder`: the protocol (`Embedder`: ``embed_text``, ``embed_image``, ``identity``), `check_identity`;
* `factory`: `load_embedder` ("minilm-lit", the embedded default, or "clip");
* `images`: reading and normalising user images (any size, transparent or white background);
* `towers`: the locked MiniLM text tower and the small CNN image tower of "minilm-lit";
* `minilm_lit`: the "minilm-lit" backend and its model files (the shipped ``assets/embedder_default.pt``);
* `clip`: transformers' CLIP, loaded offline;
* `renders`: textured and sketch renders of garments with captions (the LiT training data);
* `lit`: LiT training of the image tower against the locked text tower (``wordrobe train embedder``);
* `retrieval`: text<->image retrieval and the modality gap (``wordrobe evaluate embedder``);
* `onnx_export`: export to ONNX and the onnxruntime parity check;
* `pairs`: the weak-supervision pairs of WordRobe §3.2 (template-textured renders -> ψ, garment latents φ), cached;
* `mapping`: ``MLP_map`` (embedding -> latent), its model files (``assets/mapping_default.pt``) and identities;
* `map_train`: training the mapping (``wordrobe train mapping``);
* `garment`: prompt or picture -> latent -> mesh, and the output folders of ``wordrobe text2garment`` /
  ``image2garment``;
* `prompt_suite`: does the garment match the words (category prompts, attribute pairs);
* `edit`: CLIP-arithmetic editing with top-k latent dimensions (``wordrobe edit``);
* `compose`: two garments worn together, layer order handled before meshing (``wordrobe compose``);
* `sketches`: the shipped hand-drawn-style sketches (``assets/sketches``), drawn by code.

Nothing heavy is imported with the package; import the module you use, e.g.
``from wordrobe_lite.text.factory import load_embedder``.
"""

"""Text, sketches and images in one embedding space: the embedders (notebook 03).

* `base`: the protocol (`Embedder`: ``embed_text``, ``embed_image``, ``identity``), `check_identity`;
* `factory`: `load_embedder` ("minilm-lit", the embedded default, or "clip");
* `images`: reading and normalising user images (any size, transparent or white background);
* `towers`: the locked MiniLM text tower and the small CNN image tower of "minilm-lit";
* `minilm_lit`: the "minilm-lit" backend and its model files (the shipped ``assets/embedder_default.pt``);
* `clip`: transformers' CLIP, loaded offline;
* `renders`: textured and sketch renders of garments with captions (the LiT training data);
* `lit`: LiT training of the image tower against the locked text tower (``wordrobe train embedder``);
* `retrieval`: text<->image retrieval and the modality gap (``wordrobe evaluate embedder``);
* `onnx_export`: export to ONNX and the onnxruntime parity check;
* `sketches`: the shipped hand-drawn-style sketches (``assets/sketches``), drawn by code.

Nothing is imported with the package; import the module you use, e.g.
``from wordrobe_lite.text.embedders.factory import load_embedder``.
"""

"""Words and pictures -> garment latents (notebook 03): the embedders and the mapping.

* `embedders`: text, sketches and images in one embedding space (the protocol, "minilm-lit" and CLIP, LiT
  training, retrieval, renders, sketches, ONNX export);
* `pairs`: the weak-supervision pairs of WordRobe §3.2 (template-textured renders -> ψ, garment latents φ), cached;
* `map_net`: ``MLP_map`` (embedding -> latent) and the identities of the models it ties;
* `mapping`: the mapping's model files (``assets/mapping_default.pt``), with the prior's bank;
* `prior`: the retrieval prior over the training garments, which keeps a prompt's code on the garment manifold;
* `map_train`: training the mapping (``wordrobe train mapping``);
* `garment`: prompt or picture -> latent -> mesh, and the output folders of ``wordrobe text2garment`` /
  ``image2garment``;
* `prompt_suite`: does the garment match the words (category prompts, attribute pairs);
* `word_suite`: prompts written from the garment lexicon (`wordrobe_lite.garments.lexicon`), scored on meshes;
* `edit`: CLIP-arithmetic editing with top-k latent dimensions (``wordrobe edit``).

Two garments worn together (``wordrobe compose``) are `wordrobe_lite.latent.compose`.  Nothing is imported with the
package; import the module you use, e.g. ``from wordrobe_lite.text.garment import Text2Garment``.
"""

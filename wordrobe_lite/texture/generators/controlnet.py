"""The real texture backend: Stable Diffusion 1.5 + depth ControlNet, loaded offline (notebook 04).

WordRobe (Srivastava et al., ECCV 2024, Sec. 3.4) renders the garment's depth from the front and the back,
puts the two side by side and asks a depth-conditioned ControlNet (Zhang et al., ICCV 2023) for ONE image,
so that both halves share style and colours.  This module wraps diffusers'
`StableDiffusionControlNetPipeline` with ``lllyasviel/sd-controlnet-depth``.

Where the weights come from (first match wins; nothing is ever downloaded, ``local_files_only=True``):

1. the ``model_dir`` / ``controlnet_dir`` arguments (folders written by ``save_pretrained`` or snapshot
   folders of the Hugging Face cache);
2. the environment variables ``WORDROBE_SD_MODEL`` (Stable Diffusion 1.5 folder) and
   ``WORDROBE_CONTROLNET_DEPTH`` (depth ControlNet folder);
3. the Hugging Face cache (``HF_HUB_CACHE``, else ``HF_HOME/hub``, else ``~/.cache/huggingface/hub``) for
   the repo ids ``stable-diffusion-v1-5/stable-diffusion-v1-5`` or ``runwayml/stable-diffusion-v1-5`` and
   ``lllyasviel/sd-controlnet-depth``.

If nothing is found, `ControlNetWeightsNotFound` (a FileNotFoundError) explains how to get the weights.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from .base import GenerationResult, check_inputs

ENV_SD_MODEL = "WORDROBE_SD_MODEL"
ENV_CONTROLNET = "WORDROBE_CONTROLNET_DEPTH"
SD_REPO_IDS = ("stable-diffusion-v1-5/stable-diffusion-v1-5", "runwayml/stable-diffusion-v1-5")
CONTROLNET_REPO_IDS = ("lllyasviel/sd-controlnet-depth",)
BACKGROUND = (128, 128, 128)

_HOW_TO = (
    "To get the weights, on a machine with internet access run\n"
    "    huggingface-cli download stable-diffusion-v1-5/stable-diffusion-v1-5 \\\n"
    "        --include 'model_index.json' '*.json' '*.txt' 'unet/*.safetensors' 'vae/*.safetensors' \\\n"
    "        'text_encoder/*.safetensors'\n"
    "    huggingface-cli download lllyasviel/sd-controlnet-depth\n"
    "then copy its Hugging Face cache folder (~/.cache/huggingface/hub) here and point HF_HUB_CACHE (or "
    f"HF_HOME) at it, or set {ENV_SD_MODEL} and {ENV_CONTROLNET} to the two model folders, or pass "
    "model_dir= / controlnet_dir=.  Without these weights use the embedded backend: "
    "get_generator('procedural')."
)


class ControlNetWeightsNotFound(FileNotFoundError):
    """Stable Diffusion or depth ControlNet weights are not on this machine (the message says how to fix)."""


def hub_cache_dir() -> Path:
    """The Hugging Face hub cache folder, read from the environment at call time."""
    if os.environ.get("HF_HUB_CACHE"):
        return Path(os.environ["HF_HUB_CACHE"]).expanduser()
    if os.environ.get("HF_HOME"):
        return Path(os.environ["HF_HOME"]).expanduser() / "hub"
    return Path("~/.cache/huggingface/hub").expanduser()


def _cached_snapshot(repo_id: str, cache_dir: Path) -> Path | None:
    """Snapshot folder of `repo_id` in the hub cache, or None (never touches the network)."""
    try:
        from huggingface_hub import snapshot_download
        from huggingface_hub.errors import LocalEntryNotFoundError
    except ImportError:  # pragma: no cover - huggingface_hub comes with diffusers
        return None
    try:
        return Path(snapshot_download(repo_id, cache_dir=str(cache_dir), local_files_only=True))
    except (LocalEntryNotFoundError, OSError, ValueError):
        return None


def resolve_weights(model_dir=None, controlnet_dir=None) -> tuple[Path, Path]:
    """Folders of the Stable Diffusion 1.5 model and the depth ControlNet (see the module docstring).

    Raises `ControlNetWeightsNotFound` naming what was looked at and how to get the weights.
    """
    found = []
    for arg, env, repo_ids, marker, what in (
            (model_dir, ENV_SD_MODEL, SD_REPO_IDS, "model_index.json", "Stable Diffusion 1.5"),
            (controlnet_dir, ENV_CONTROLNET, CONTROLNET_REPO_IDS, "config.json", "depth ControlNet")):
        looked = []
        if arg is None and os.environ.get(env):
            arg, source = os.environ[env], f"${env}"
        else:
            source = "argument"
        if arg is not None:
            path = Path(arg).expanduser()
            if not (path / marker).is_file():
                raise ControlNetWeightsNotFound(
                    f"{what} weights not found: {source} points to {str(path)!r}, which has no {marker}.\n"
                    + _HOW_TO)
            found.append(path)
            continue
        cache = hub_cache_dir()
        for rid in repo_ids:
            snap = _cached_snapshot(rid, cache)
            looked.append(f"{rid} in {cache}")
            if snap is not None and (snap / marker).is_file():
                found.append(snap)
                break
        else:
            raise ControlNetWeightsNotFound(
                f"{what} weights not found (looked for {', '.join(looked)}; ${env} is not set).\n" + _HOW_TO)
    return found[0], found[1]


def target_size(height: int, width: int, resolution: int = 512, max_side: int = 1024,
                multiple: int = 8) -> tuple[int, int]:
    """Generation size (h, w) for an (height, width) input: short side about `resolution`, aspect kept.

    The long side is capped at `max_side` and both sides are rounded to multiples of `multiple`
    (Stable Diffusion's VAE downsamples by 8), e.g. a 512 x 1024 composite stays 512 x 1024 and a
    300 x 200 view becomes 768 x 512.
    """
    if height < 1 or width < 1:
        raise ValueError(f"image size must be positive, got {height} x {width}")
    scale = resolution / min(height, width)
    scale = min(scale, max_side / max(height, width))
    h = max(multiple, int(round(height * scale / multiple)) * multiple)
    w = max(multiple, int(round(width * scale / multiple)) * multiple)
    return h, w


def truncated_words(tokenizer, text: str) -> list[str]:
    """Words of `text` beyond the text encoder's token window (CLIP: 77 tokens), which SD never sees."""
    limit = int(getattr(tokenizer, "model_max_length", 77) or 77) - 2   # start and end tokens
    if limit <= 0 or limit > 10_000:
        return []
    used, out = 0, []
    for word in text.split():
        used += len(tokenizer(word, add_special_tokens=False).input_ids)
        if used > limit:
            out.append(word)
    return out


class ControlNetGenerator:
    """Depth-conditioned Stable Diffusion texture backend (SD 1.5 + sd-controlnet-depth), offline.

    Args:
        model_dir, controlnet_dir: weight folders; None: environment variables, then the HF cache.
        device: "auto" (CUDA when available, else CPU), "cpu", "cuda", ...
        steps: denoising steps; guidance_scale: classifier-free guidance weight.
        dtype: None (float16 on CUDA, float32 on CPU), "float32"/"float16" or a torch dtype;
            float16 on CPU is refused (too slow and inaccurate there).
        resolution, max_side: generation size (see `target_size`).
        negative_prompt: text to steer away from; default asks for no lighting/shadows (albedo-like).
        controlnet_scale: strength of the depth conditioning.
        scheduler: "unipc" (UniPCMultistepScheduler, good at 20 steps) or "default" (the model's own).
        pipeline: an already built `StableDiffusionControlNetPipeline`-compatible callable; skips loading.
        prompt_suffix: appended to every prompt (fabric texture wording).
        progress: show diffusers' progress bar.
    The pipeline is loaded on first use (`load()`), weight folders are resolved at construction.
    """

    name = "controlnet"

    def __init__(self, model_dir=None, controlnet_dir=None, device: str = "auto", steps: int = 20,
                 guidance_scale: float = 7.5, dtype=None, *, resolution: int = 512, max_side: int = 1024,
                 negative_prompt: str | None = "shadows, lighting, shading, background, text, watermark",
                 controlnet_scale: float = 1.0, scheduler: str = "unipc", pipeline=None,
                 prompt_suffix: str = ", fabric texture, flat lighting", progress: bool = False):
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        if resolution < 8 or max_side < resolution:
            raise ValueError("resolution must be >= 8 and max_side >= resolution")
        if scheduler not in ("unipc", "default"):
            raise ValueError(f"scheduler must be 'unipc' or 'default', got {scheduler!r}")
        self.steps = int(steps)
        self.guidance_scale = float(guidance_scale)
        self.resolution = int(resolution)
        self.max_side = int(max_side)
        self.negative_prompt = negative_prompt
        self.controlnet_scale = float(controlnet_scale)
        self.scheduler = scheduler
        self.prompt_suffix = prompt_suffix
        self.progress = bool(progress)
        self._device_arg = device
        self._dtype_arg = dtype
        self._pipe = pipeline
        if pipeline is None:
            self.model_dir, self.controlnet_dir = resolve_weights(model_dir, controlnet_dir)
        else:
            self.model_dir = self.controlnet_dir = None

    # -- loading --------------------------------------------------------------------------------------
    def _device_and_dtype(self):
        device = self._device_arg
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        device = torch.device(device)
        dtype = self._dtype_arg
        if isinstance(dtype, str):
            if dtype not in ("float32", "float16", "bfloat16"):
                raise ValueError(f"dtype must be 'float32', 'float16' or 'bfloat16', got {dtype!r}")
            dtype = getattr(torch, dtype)
        if dtype is None:
            dtype = torch.float16 if device.type == "cuda" else torch.float32
        if device.type == "cpu" and dtype == torch.float16:
            raise ValueError("float16 on CPU is not supported; use dtype='float32' (the CPU default)")
        return device, dtype

    def load(self):
        """Build (once) and return the diffusers pipeline, offline; raises ControlNetWeightsNotFound."""
        if self._pipe is not None:
            return self._pipe
        try:
            from diffusers import ControlNetModel, StableDiffusionControlNetPipeline, UniPCMultistepScheduler
        except ImportError as exc:  # pragma: no cover - diffusers is installed with the "real" extra
            raise ImportError("the ControlNet backend needs diffusers and transformers: "
                              "pip install 'wordrobe_lite[real]'") from exc
        device, dtype = self._device_and_dtype()
        try:
            with warnings.catch_warnings():  # newer diffusers renamed torch_dtype to dtype
                warnings.simplefilter("ignore", FutureWarning)
                controlnet = ControlNetModel.from_pretrained(str(self.controlnet_dir), torch_dtype=dtype,
                                                             local_files_only=True)
                pipe = StableDiffusionControlNetPipeline.from_pretrained(
                    str(self.model_dir), controlnet=controlnet, safety_checker=None, feature_extractor=None,
                    requires_safety_checker=False, torch_dtype=dtype, local_files_only=True)
        except OSError as exc:   # includes huggingface_hub's LocalEntryNotFoundError
            raise ControlNetWeightsNotFound(
                f"could not load the weights from {self.model_dir} and {self.controlnet_dir}: {exc}\n"
                + _HOW_TO) from exc
        if self.scheduler == "unipc":
            pipe.scheduler = UniPCMultistepScheduler.from_config(pipe.scheduler.config)
        pipe = pipe.to(device)
        pipe.set_progress_bar_config(disable=not self.progress)
        self._pipe = pipe
        return pipe

    # -- generation -----------------------------------------------------------------------------------
    def control_image(self, depth: np.ndarray, size_hw: tuple[int, int]):
        """The ControlNet condition: depth as a 3-channel PIL image, near bright, resized to size_hw."""
        img = Image.fromarray(np.clip(np.rint(depth * 255.0), 0, 255).astype(np.uint8), mode="L")
        img = img.resize((size_hw[1], size_hw[0]), Image.BILINEAR)
        return img.convert("RGB")

    def generate(self, depth, mask, prompt: str, seed: int = 0, surface=None, normals=None
                 ) -> GenerationResult:
        """Texture image for `prompt` conditioned on `depth` (notebook 04).

        The depth (near = 1) becomes a 3-channel control image, resized so the short side is about
        `resolution` (multiples of 8, aspect kept), the image is generated with a seeded torch Generator
        and resized back to the input size; pixels outside `mask` get the neutral background.
        `surface` and `normals` are accepted for protocol compatibility and not used.  ``ignored`` lists
        the words past the 77-token window of the text encoder (Stable Diffusion never sees them).
        """
        depth, mask, surface, normals, seed = check_inputs(depth, mask, prompt, seed, surface, normals)
        H, W = depth.shape
        h, w = target_size(H, W, self.resolution, self.max_side)
        pipe = self.load()
        device = getattr(pipe, "device", torch.device("cpu"))
        gen_device = "cpu" if getattr(device, "type", "cpu") == "mps" else device
        generator = torch.Generator(device=gen_device).manual_seed(seed)
        text = (prompt.strip() or "plain fabric") + (self.prompt_suffix or "")
        with torch.inference_mode():
            out = pipe(text, image=self.control_image(depth, (h, w)), height=h, width=w,
                       num_inference_steps=self.steps, guidance_scale=self.guidance_scale,
                       negative_prompt=self.negative_prompt, generator=generator,
                       controlnet_conditioning_scale=self.controlnet_scale, output_type="np")
        images = out.images if hasattr(out, "images") else out[0]
        arr = np.asarray(images[0], dtype=np.float32)
        arr = np.clip(np.rint(arr * 255.0), 0, 255).astype(np.uint8)
        if arr.shape[:2] != (H, W):
            arr = np.asarray(Image.fromarray(arr).resize((W, H), Image.BICUBIC))
        image = np.empty((H, W, 3), np.uint8)
        image[:] = np.asarray(BACKGROUND, np.uint8)
        image[mask] = arr[mask]
        understood = {
            "prompt": prompt,
            "text_sent": text,
            "negative_prompt": self.negative_prompt,
            "steps": self.steps,
            "guidance_scale": self.guidance_scale,
            "generation_size": [h, w],
            "model_dir": None if self.model_dir is None else str(self.model_dir),
            "controlnet_dir": None if self.controlnet_dir is None else str(self.controlnet_dir),
            "note": "the whole prompt is interpreted by Stable Diffusion's CLIP text encoder",
        }
        tokenizer = getattr(pipe, "tokenizer", None)
        ignored = []
        if tokenizer is not None:   # the user's words past the window (the suffix may be cut too)
            words = text.split()
            first_cut = len(words) - len(truncated_words(tokenizer, text))
            ignored = (prompt.strip() or "plain fabric").split()[first_cut:]
        return GenerationResult(image=image, understood=understood, ignored=ignored, backend=self.name,
                                seed=seed)

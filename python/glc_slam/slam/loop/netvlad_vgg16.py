"""The official NetVLAD model (VGG16 conv5_3 + NetVLAD, e.g. trained on Pitts30k), loaded from
a checkpoint file given in the config (`loop.netvlad_checkpoint`); it cannot be downloaded
on these machines. Layout of the checkpoints of the public PyTorch port: a dict whose
`state_dict` holds `encoder.{i}.weight|bias` for the 13 convolutions of torchvision's
`vgg16().features[:-2]` (i = 0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28) and
`pool.conv.weight` (K, 512, 1, 1) [+ `pool.conv.bias`] and `pool.centroids` (K, 512).

The VGG16 encoder is built here from plain torch layers (no torchvision), so that the same
file loads with any torch."""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F

VGG16_CHANNELS = [64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512]


def vgg16_encoder() -> torch.nn.Sequential:
    """torchvision's vgg16().features[:-2]: ends with conv5_3, before its ReLU."""
    layers, channels = [], 3
    for item in VGG16_CHANNELS:
        if item == "M":
            layers.append(torch.nn.MaxPool2d(2, 2))
        else:
            layers += [torch.nn.Conv2d(channels, item, 3, padding=1), torch.nn.ReLU(inplace=True)]
            channels = item
    return torch.nn.Sequential(*layers[:-1])


def _load_weights(path: Path):
    """The checkpoint's tensors and plain containers only (torch.load with weights_only):
    a third-party download must not run code when it is read. The public port's checkpoints
    also hold numpy scalars (their best score), which are data and allowed."""
    import pickle

    import numpy as np

    numpy_data = [np.dtype, type(np.dtype("float64")), type(np.dtype("float32"))]
    try:
        numpy_data.append(np._core.multiarray.scalar)
    except AttributeError:  # numpy < 2
        numpy_data.append(np.core.multiarray.scalar)
    try:
        with torch.serialization.safe_globals(numpy_data):
            return torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError) as error:
        reason = (str(error).splitlines() or [type(error).__name__])[0]  # EOFError: no text
        raise ValueError(
            f"{path}: not read as a NetVLAD checkpoint: it holds more than tensors, containers "
            f"and numbers, or is damaged ({reason})"
        ) from None


class OfficialNetVLAD(torch.nn.Module):
    def __init__(self, clusters: int):
        super().__init__()
        self.encoder = vgg16_encoder()
        self.assign = torch.nn.Conv2d(512, clusters, 1, bias=True)
        self.centroids = torch.nn.Parameter(torch.zeros(clusters, 512))

    @classmethod
    def from_checkpoint(cls, path) -> OfficialNetVLAD:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"NetVLAD checkpoint not found: {path}")
        blob = _load_weights(path)
        state = blob.get("state_dict", blob) if isinstance(blob, dict) else None
        if not isinstance(state, dict) or "pool.centroids" not in state:
            raise ValueError(
                f"{path}: not a NetVLAD checkpoint (no pool.centroids in its state_dict)"
            )
        state = {k.removeprefix("module."): v for k, v in state.items()}
        centroids = state["pool.centroids"]
        if not isinstance(centroids, torch.Tensor) or centroids.ndim != 2:
            raise ValueError(f"{path}: pool.centroids must be a (clusters, 512) tensor")
        model = cls(centroids.shape[0])
        encoder = {
            k.removeprefix("encoder."): v for k, v in state.items() if k.startswith("encoder.")
        }
        try:
            model.encoder.load_state_dict(encoder, strict=True)
        except RuntimeError as error:  # missing, unexpected or misshapen VGG16 weights
            problem = " ".join(str(error).split())[:200]
            raise ValueError(f"{path}: not a NetVLAD VGG16 checkpoint ({problem})") from None
        bias = state.get("pool.conv.bias", torch.zeros(len(model.centroids)))
        expected = {
            "pool.conv.weight": (state.get("pool.conv.weight"), model.assign.weight),
            "pool.conv.bias": (bias, model.assign.bias),
            "pool.centroids": (centroids, model.centroids),
        }
        for name, (value, target) in expected.items():
            if not isinstance(value, torch.Tensor) or value.shape != target.shape:
                got = tuple(value.shape) if isinstance(value, torch.Tensor) else "none"
                raise ValueError(
                    f"{path}: {name} must be a tensor of shape {tuple(target.shape)}, got {got}"
                )
            target.data = value.float()
        return model.eval()

    @torch.no_grad()
    def forward(self, images: torch.Tensor) -> torch.Tensor:  # (B, 3, H, W) -> (B, K * 512)
        x = F.normalize(self.encoder(images), dim=1)
        a = torch.softmax(self.assign(x), dim=1).flatten(2)  # (B, K, N)
        x = x.flatten(2)  # (B, D, N)
        vlad = torch.einsum("bkn,bdn->bkd", a, x) - a.sum(2)[..., None] * self.centroids[None]
        return F.normalize(F.normalize(vlad, dim=2).flatten(1), dim=1)


class OfficialRecognizer:
    """Same interface as PlaceRecognizer; no fitting (the centroids come trained)."""

    def __init__(self, checkpoint, device="cpu", input_width: int = 640):
        self.device = torch.device(device)
        self.checkpoint = Path(checkpoint)
        self.model = OfficialNetVLAD.from_checkpoint(checkpoint).to(self.device)
        self.input_width = input_width

        class _Ready:
            initialised = True

        self.vlad = _Ready()

    def __getstate__(self) -> dict:
        # A run's checkpoint names the weights file (the run's config does too) instead of
        # repeating its ~60 MB; resume reads it again, as the run did.
        return {"checkpoint": self.checkpoint, "device": self.device, "width": self.input_width}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["checkpoint"], state["device"], state["width"])

    def fit(self, images, seed: int = 0) -> None:  # the checkpoint's centroids are trained
        return None

    @torch.no_grad()
    def describe(self, rgb) -> torch.Tensor:
        from glc_slam.slam.loop.descriptors import imagenet_input

        image = imagenet_input(rgb, self.device, self.input_width, multiple=16)
        return self.model(image)[0]

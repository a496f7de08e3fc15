"""The released Keras graphs (architectures.md §2.1 and §3.2, provenance [G]) as model configs.

Used for weights-only `.h5` files that come without their JSON: the layer names are the exact
released names (`conv2d_6` … `conv2d_15` for FUnIE-GAN, `conv2d_1` … `conv2d_48` for Deep SESR), so
the authors' files match by name. `tests/importers` checks these configs against the JSON graphs in
`../shared/reference/architectures` (names, inbound layers and every field the converter reads).
"""

from __future__ import annotations

from typing import Any


class _Cfg:
    def __init__(self, name: str) -> None:
        self.name = name
        self.layers: list[dict[str, Any]] = []

    def add(self, cls: str, name: str, inputs: list[str], **config: Any) -> str:
        self.layers.append(
            {
                "class_name": cls,
                "name": name,
                "config": {"name": name, **config},
                "inbound_nodes": [[[i, 0, 0, {}] for i in inputs]] if inputs else [],
            }
        )
        return name

    def input(self, name: str, h: int, w: int) -> str:
        return self.add("InputLayer", name, [], batch_input_shape=[None, h, w, 3], dtype="float32")

    def conv(self, name: str, x: str, filters: int, k: int, s: int = 1, act: str = "linear") -> str:
        return self.add(
            "Conv2D",
            name,
            [x],
            filters=filters,
            kernel_size=[k, k],
            strides=[s, s],
            padding="same",
            data_format="channels_last",
            dilation_rate=[1, 1],
            activation=act,
            use_bias=True,
        )

    def bn(self, name: str, x: str, momentum: float) -> str:
        return self.add(
            "BatchNormalization", name, [x], axis=-1, momentum=momentum, epsilon=0.001, center=True, scale=True
        )

    def model(self, inputs: list[str], outputs: list[str], keras_version: str) -> dict[str, Any]:
        return {
            "class_name": "Model",
            "keras_version": keras_version,
            "backend": "tensorflow",
            "config": {
                "name": self.name,
                "layers": self.layers,
                "input_layers": [[i, 0, 0] for i in inputs],
                "output_layers": [[o, 0, 0] for o in outputs],
            },
        }


def funie_gan_generator(unpaired: bool = False) -> dict[str, Any]:
    """FUnIE-GAN generator [G]: released `gen_p/model_15320_` (paired) / `gen_up/model_35442_` (unpaired)."""
    g = _Cfg("model_3")
    x = g.input("input_6", 256, 256)
    e1 = g.add("LeakyReLU", "leaky_re_lu_5", [g.conv("conv2d_6", x, 32, 5, 2)], alpha=0.2)
    skips = [e1]
    h = e1
    for i, (f, k) in enumerate([(128, 4), (256, 4), (256, 3), (256, 3)]):
        c = g.conv(f"conv2d_{7 + i}", h, f, k, 2)
        a = g.add("LeakyReLU", f"leaky_re_lu_{6 + i}", [c], alpha=0.2)
        h = g.bn(f"batch_normalization_{4 + i}", a, 0.8)
        skips.append(h)
    # decoder: Up2 → conv(ReLU) → BN → concat(BN, skip): skips e4, e3, e2, e1
    for i, f in enumerate([256, 256, 128, 32]):
        u = g.add(
            "UpSampling2D",
            f"up_sampling2d_{1 + i}",
            [h],
            size=[2, 2],
            data_format="channels_last",
            interpolation="nearest",
        )
        c = g.conv(f"conv2d_{11 + i}", u, f, 3, 1, "relu")
        bnv = g.bn(f"batch_normalization_{8 + i}", c, 0.8)
        h = g.add("Concatenate", f"concatenate_{2 + i}", [bnv, skips[3 - i]], axis=-1)
    u = g.add("UpSampling2D", "up_sampling2d_5", [h], size=[2, 2], data_format="channels_last", interpolation="nearest")
    out = g.conv("conv2d_15", u, 3, 4, 1, "tanh")
    return g.model([x], [out], "2.2.0" if unpaired else "2.2.4")


def deep_sesr_2x_fenet1d() -> dict[str, Any]:
    """Deep SESR 2× with FENet-1d [G]: input_3 240×320 → conv2d_42 (LR), conv2d_45 (2×), conv2d_48 (saliency)."""
    g = _Cfg("model_1")
    x = g.input("input_3", 240, 320)
    c1 = g.conv("conv2d_1", x, 64, 3)
    h = g.conv("conv2d_2", c1, 64, 3)
    cat_n = 0
    fusion: str | None = None
    adds: list[str] = []
    for j in range(1, 10):
        inp = h
        cat = inp
        for s in range(3):
            conv = g.conv(f"conv2d_{4 * j - 1 + s}", cat, 64, 3)
            bnv = g.bn(f"batch_normalization_{3 * j - 2 + s}", conv, 0.5)
            act = g.add("Activation", f"activation_{3 * j - 2 + s}", [bnv], activation="relu")
            cat_n += 1
            cat = g.add("Concatenate", f"concatenate_{cat_n}", [cat, act], axis=-1)
        fuse = g.conv(f"conv2d_{4 * j + 2}", cat, 64, 1)
        h = g.add("Add", f"add_{j}", [fuse, inp])
        adds.append(h)
        if j >= 2:  # global dense fusion, created right after each block from the second on
            cat_n += 1
            fusion = g.add("Concatenate", f"concatenate_{cat_n}", [fusion or adds[0], h], axis=-1)
    assert fusion is not None
    f1 = g.conv("conv2d_39", fusion, 64, 1)
    f2 = g.conv("conv2d_40", f1, 64, 1)
    a10 = g.add("Add", "add_10", [f2, c1])
    trunk = g.conv("conv2d_41", a10, 128, 1)
    lr = g.conv("conv2d_42", trunk, 3, 3, 1, "tanh")
    s1 = g.conv("conv2d_43", trunk, 64, 1)
    up = g.add(
        "UpSampling2D", "up_sampling2d_1", [s1], size=[2, 2], data_format="channels_last", interpolation="nearest"
    )
    s2 = g.add("Activation", "activation_28", [g.conv("conv2d_44", up, 256, 3)], activation="relu")
    hr = g.conv("conv2d_45", s2, 3, 3, 1, "tanh")
    a1 = g.conv("conv2d_46", adds[-1], 64, 3)
    a2 = g.conv("conv2d_47", a1, 32, 3)
    sal = g.conv("conv2d_48", a2, 1, 3, 1, "sigmoid")
    return g.model([x], [lr, hr, sal], "2.2.4")


GRAPHS = {
    "funie-gan-paired": lambda: funie_gan_generator(False),
    "funie-gan-unpaired": lambda: funie_gan_generator(True),
    "deep-sesr-2x-1d": deep_sesr_2x_fenet1d,
}
# the file name of the same graph in ../shared/reference/architectures
REFERENCE_JSON = {
    "funie-gan-paired": "funie_gan_generator_paired.keras.json",
    "funie-gan-unpaired": "funie_gan_generator_unpaired.keras.json",
    "deep-sesr-2x-1d": "deep_sesr_2x_fenet1d.keras.json",
}

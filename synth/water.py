r"""Underwater image formation: Akkaynak & Treibitz's revised model with Jerlov water types.

Model (Akkaynak & Treibitz 2018, "A revised underwater image formation model", CVPR; and 2019,
"Sea-thru", CVPR -- dissertation refs ``akkaynak2018revised`` / ``akkaynak2019sea``)::

    I_c = J_c * exp(-beta_D_c(v_D) * z)  +  B_inf_c * (1 - exp(-beta_B_c(v_B) * z))

per colour channel ``c``, with ``z`` the range along the line of sight. The point of the revised
model is that the *wideband* coefficients of a camera channel are not constants: the direct-signal
coefficient ``beta_D`` depends on range, reflectance, illumination spectrum and camera response
(``v_D``), the backscatter coefficient ``beta_B`` on the veiling-light spectrum and camera response
(``v_B``), so ``beta_D != beta_B``. We obtain both exactly that way, by integrating spectra::

    T_c(d, z)   = sum_l S_c(l) E0(l) exp(-K_d(l) d) exp(-c(l) z)  /  sum_l S_c(l) E0(l)
    B_c(z)      = sum_l S_c(l) B_inf(l) (1 - exp(-c(l) z))        /  sum_l S_c(l)
    B_inf(l)    = k_B * omega(l) * E0(l) exp(-K_d(l) d_cam),   omega(l) = 1 - a_w(l) / c(l)

    beta_D_c(z) = -ln(T_c(0, z)) / z         (range-dependent, reported in the manifest)
    beta_B_c    = -ln(1 - B_c(z) / B_c(inf)) / z

where ``d`` is the water depth of the scene point (sunlight travels down ``d`` metres before it
lights the point: *depth-dependent illumination colour*) and ``d_cam`` the camera depth.
The direct signal per pixel is ``J_c * T_c(d_point, z)`` (scene albedo assumed flat inside a
channel's band); camera-mounted lamps light the scene over ``z`` and it is seen over ``z`` again:
``J_spot_c * T_c(0, 2 z)``. Open-water pixels (no hit) see ``B_c(inf)``.

Coefficients (``JERLOV_KD``): diffuse attenuation ``K_d(lambda)`` [1/m] of downwelling irradiance
for the ten Jerlov water types, Jerlov (1976) *Marine Optics*, 2nd ed., Table XXVII p. 135, at
400, 425, ..., 700 nm (the tabulation also used by Solonenko & Mobley 2015 and Akkaynak et al.
2017, "What is the space of attenuation coefficients in underwater computer vision?"). Values:

=====  ======================================================================================
type    400   425   450   475   500   525   550   575   600   625   650   675   700 nm
=====  ======================================================================================
I      .027  .022  .019  .018  .027  .043  .063  .089  .235  .305  .360  .420  .560
IA     .038  .031  .026  .025  .032  .048  .067  .094  .240  .310  .370  .430  .570
IB     .051  .042  .036  .033  .042  .054  .072  .099  .245  .315  .375  .435  .580
II     .096  .081  .068  .062  .070  .076  .089  .115  .260  .335  .400  .465  .610
III    .185  .160  .135  .116  .115  .116  .120  .148  .295  .375  .445  .520  .660
1C     .510  .360  .250  .170  .140  .130  .120  .150  .300  .370  .450  .510  .650
3C     .780  .540  .390  .290  .220  .200  .190  .210  .330  .400  .460  .560  .710
5C     1.10  .780  .560  .430  .360  .310  .300  .330  .400  .480  .540  .650  .800
7C     1.60  1.20  .890  .710  .580  .490  .460  .460  .480  .540  .630  .780  .920
9C     2.40  1.90  1.60  1.23  .990  .780  .630  .580  .600  .650  .760  .920  1.10
=====  ======================================================================================

They are linearly interpolated to a 10 nm grid. Beam attenuation for the line of sight is
``c(l) = s_c * K_d(l)`` (``attenuation_scale`` ``s_c`` >= 1: beam attenuation exceeds diffuse
attenuation, more so in turbid water); ``a_w`` is pure-water absorption after Pope & Fry (1997)
(``PURE_WATER_A``, rounded). Camera response ``S_c``: Gaussians centred at 600 / 535 / 460 nm
(sigma 30 / 32 / 25 nm), a generic CMOS approximation; sunlight ``E0`` is taken flat (white balanced
in air), so the clean image ``J`` is the in-air, white-light render.

Further degradations applied in :func:`degrade` (order): forward scatter (range-weighted Gaussian
blur of the direct signal), veiling light brightening towards the surface (``exp(sin(elev)/s_c)``),
artificial spot lights (cone falloff and inverse-square distance in the renderer, their own
backscatter glow), marine snow / suspended particles (attenuated, occluded by the scene),
auto-exposure (low light: darker target, higher gain), vignetting, Poisson-Gaussian sensor noise,
sRGB encoding, 8-bit quantisation and JPEG artefacts.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import cv2
import numpy as np

__all__ = [
    "WATER_TYPES",
    "OPEN_OCEAN",
    "COASTAL",
    "JERLOV_WAVELENGTHS",
    "JERLOV_KD",
    "PURE_WATER_A",
    "CAMERA_CENTERS_NM",
    "WaterParams",
    "Optics",
    "RandomizationRanges",
    "PRESETS",
    "random_water",
    "degrade",
    "srgb_encode",
    "srgb_decode",
    "parse_water",
]

JERLOV_WAVELENGTHS = np.arange(400, 701, 25, dtype=np.float64)
JERLOV_KD: dict[str, list[float]] = {
    "I": [0.027, 0.022, 0.019, 0.018, 0.027, 0.043, 0.063, 0.089, 0.235, 0.305, 0.36, 0.42, 0.56],
    "IA": [0.038, 0.031, 0.026, 0.025, 0.032, 0.048, 0.067, 0.094, 0.24, 0.31, 0.37, 0.43, 0.57],
    "IB": [0.051, 0.042, 0.036, 0.033, 0.042, 0.054, 0.072, 0.099, 0.245, 0.315, 0.375, 0.435, 0.58],
    "II": [0.096, 0.081, 0.068, 0.062, 0.07, 0.076, 0.089, 0.115, 0.26, 0.335, 0.4, 0.465, 0.61],
    "III": [0.185, 0.16, 0.135, 0.116, 0.115, 0.116, 0.12, 0.148, 0.295, 0.375, 0.445, 0.52, 0.66],
    "1C": [0.51, 0.36, 0.25, 0.17, 0.14, 0.13, 0.12, 0.15, 0.3, 0.37, 0.45, 0.51, 0.65],
    "3C": [0.78, 0.54, 0.39, 0.29, 0.22, 0.2, 0.19, 0.21, 0.33, 0.4, 0.46, 0.56, 0.71],
    "5C": [1.1, 0.78, 0.56, 0.43, 0.36, 0.31, 0.3, 0.33, 0.4, 0.48, 0.54, 0.65, 0.8],
    "7C": [1.6, 1.2, 0.89, 0.71, 0.58, 0.49, 0.46, 0.46, 0.48, 0.54, 0.63, 0.78, 0.92],
    "9C": [2.4, 1.9, 1.6, 1.23, 0.99, 0.78, 0.63, 0.58, 0.6, 0.65, 0.76, 0.92, 1.1],
}
WATER_TYPES = list(JERLOV_KD)
OPEN_OCEAN = ["I", "IA", "IB", "II", "III"]
COASTAL = ["1C", "3C", "5C", "7C", "9C"]
#: pure-water absorption a_w [1/m] at JERLOV_WAVELENGTHS (Pope & Fry 1997, rounded)
PURE_WATER_A = [0.0066, 0.0048, 0.0092, 0.0114, 0.0204, 0.0417, 0.0565, 0.0794, 0.2224, 0.2831, 0.34, 0.448, 0.624]
CAMERA_CENTERS_NM = (600.0, 535.0, 460.0)
CAMERA_SIGMAS_NM = (30.0, 32.0, 25.0)

_LAM = np.arange(400.0, 701.0, 10.0)
_S = np.stack([np.exp(-0.5 * ((_LAM - m) / s) ** 2) for m, s in zip(CAMERA_CENTERS_NM, CAMERA_SIGMAS_NM)])
_S /= _S.sum(axis=1, keepdims=True)  # (3, L): channel weights, E0 flat
_AW = np.interp(_LAM, JERLOV_WAVELENGTHS, PURE_WATER_A)

# LUT grids: water depth of the lit point (m) and range (m)
_D_STEP, _D_N = 1.0, 61
_R_STEP, _R_N = 0.5, 161
R_MAX = _R_STEP * (_R_N - 1)  #: ranges beyond this are treated as open water (80 m)


def srgb_decode(x: np.ndarray) -> np.ndarray:
    """sRGB [0, 1] -> linear (approximate gamma 2.2)."""
    return np.power(np.clip(x, 0, 1), 2.2)


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """Linear -> sRGB [0, 1] (gamma 1/2.2)."""
    return np.power(np.clip(x, 0, 1), 1 / 2.2)


@dataclass
class WaterParams:
    """Every parameter of the water and the camera degradations of one sample (all JSON-able)."""

    jerlov: str = "IB"  #: Jerlov water type (see WATER_TYPES)
    surface_z: float = 10.0  #: world z of the sea surface (the seabed is near z = 0), metres
    attenuation_scale: float = 1.3  #: c(l) / K_d(l) for the line of sight
    veil: float = 1.0  #: veiling-light brightness k_B (scattering strength)
    forward_scatter: float = 0.5  #: 0..1 strength of range-dependent blur
    snow: float = 0.3  #: marine-snow density 0..1
    vignetting: float = 0.3  #: 0..1 corner darkening
    spot_power: float = 0.0  #: artificial lights (0 = off), relative to sunlight at 1 m
    spot_cone_deg: float = 30.0  #: half-angle of the lamp cone
    exposure: float = 0.40  #: auto-exposure target: mean sRGB brightness
    low_light: float = 0.0  #: 0..1, darker exposure with more gain noise
    noise: float = 0.01  #: read-noise std (linear units)
    jpeg_quality: int = 0  #: 0 = no JPEG round-trip
    caustics: float = 0.4  #: 0..1 sunlight caustics strength (shallow water only)
    sun_elevation_deg: float = 65.0
    sun_azimuth_deg: float = 30.0
    ambient: float = 0.45  #: diffuse sky-light share

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> WaterParams:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})

    def sun_direction(self) -> np.ndarray:
        """Unit vector *towards* the sun (world, z up), refracted sky light from above."""
        el, az = np.radians(self.sun_elevation_deg), np.radians(self.sun_azimuth_deg)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def parse_water(spec: str | None) -> dict:
    """``"jerlov:II"`` / ``"II"`` / ``"jerlov:1C,surface_z=6"`` -> WaterParams overrides."""
    if not spec:
        return {}
    out: dict = {}
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip()] = float(v) if k.strip() != "jerlov" else v.strip()
            continue
        t = part.split(":", 1)[1] if part.lower().startswith("jerlov:") else part
        t = t.strip().upper()
        if t not in JERLOV_KD:
            raise ValueError(f"unknown Jerlov water type {t!r}; choose from {', '.join(WATER_TYPES)}")
        out["jerlov"] = t
    if "jerlov" in out and out["jerlov"].upper() not in JERLOV_KD:
        raise ValueError(f"unknown Jerlov water type {out['jerlov']!r}")
    return out


class Optics:
    """Spectrally integrated transmission / backscatter lookup tables for one :class:`WaterParams`
    and camera depth. Build cost ~2 ms."""

    def __init__(self, water: WaterParams, camera_z: float = 0.0) -> None:
        if water.jerlov not in JERLOV_KD:
            raise ValueError(f"unknown Jerlov water type {water.jerlov!r}; choose from {', '.join(WATER_TYPES)}")
        self.water = water
        self.kd = np.interp(_LAM, JERLOV_WAVELENGTHS, JERLOV_KD[water.jerlov])
        self.c = water.attenuation_scale * self.kd
        self.camera_depth = max(0.0, water.surface_z - camera_z)
        d = np.arange(_D_N) * _D_STEP
        r = np.arange(_R_N) * _R_STEP
        # direct transmission LUT (D, R, 3): spectral sum over l of S_c * exp(-Kd d - c r)
        ed = np.exp(-np.outer(d, self.kd))  # (D, L)
        er = np.exp(-np.outer(r, self.c))  # (R, L)
        self.lut_direct = ((ed[:, None, :] * er[None, :, :]) @ _S.T).astype(np.float32)
        omega = np.clip(1.0 - _AW / np.maximum(self.c, 1e-6), 0.05, 0.98)
        self.binf_spectrum = water.veil * 0.22 * omega * np.exp(-self.kd * self.camera_depth)
        self.lut_back = ((1.0 - er) * self.binf_spectrum) @ _S.T  # (R, 3)
        self.b_inf = self.binf_spectrum @ _S.T  # (3,)
        self._d = d
        self._r = r

    # ---- queries (used by tests and the manifest) ----
    def transmission(self, range_m, depth_m=0.0) -> np.ndarray:
        """Direct-signal transmission ``T_c(d, z)`` per channel, shape ``(..., 3)``."""
        z = np.asarray(range_m, float)
        d = np.broadcast_to(np.asarray(depth_m, float), z.shape)
        spec = np.exp(-d[..., None] * self.kd - z[..., None] * self.c)
        return spec @ _S.T

    def backscatter(self, range_m) -> np.ndarray:
        z = np.asarray(range_m, float)
        return ((1.0 - np.exp(-z[..., None] * self.c)) * self.binf_spectrum) @ _S.T

    def beta_d(self, range_m: float) -> np.ndarray:
        """Wideband direct-signal attenuation ``beta_D_c(z)`` [1/m] (horizontal path)."""
        z = max(float(range_m), 1e-3)
        return -np.log(self.transmission(z)) / z

    def beta_b(self, range_m: float = 5.0) -> np.ndarray:
        z = max(float(range_m), 1e-3)
        return -np.log(np.clip(1.0 - self.backscatter(z) / self.b_inf, 1e-9, 1)) / z

    def summary(self) -> dict:
        return {
            "beta_D_1m": self.beta_d(1.0).round(4).tolist(),
            "beta_D_10m": self.beta_d(10.0).round(4).tolist(),
            "beta_B_5m": self.beta_b(5.0).round(4).tolist(),
            "B_inf": self.b_inf.round(5).tolist(),
            "camera_depth_m": round(self.camera_depth, 3),
        }

    # ---- per-pixel lookups ----
    def direct_map(self, point_depth: np.ndarray, rng_m: np.ndarray) -> np.ndarray:
        """``T_c(d, z)`` for per-pixel depth-below-surface ``d`` and range ``z``: ``(H, W, 3)`` float32."""
        mx = (np.clip(rng_m, 0, R_MAX) / _R_STEP).astype(np.float32)
        my = (np.clip(point_depth, 0, (_D_N - 1) * _D_STEP) / _D_STEP).astype(np.float32)
        return cv2.remap(self.lut_direct, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def backscatter_map(self, rng_m: np.ndarray) -> np.ndarray:
        mx = (np.clip(rng_m, 0, R_MAX) / _R_STEP).astype(np.float32)
        lut = self.lut_back.astype(np.float32)[None]  # (1, R, 3)
        return cv2.remap(lut, mx, np.zeros_like(mx), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


# ----------------------------------------------------------------------------------------------
# domain randomisation
# ----------------------------------------------------------------------------------------------


@dataclass
class RandomizationRanges:
    """Distributions the default randomisation draws :class:`WaterParams` from."""

    types: dict[str, float] = field(default_factory=lambda: {t: 1.0 for t in WATER_TYPES})
    surface_z: tuple[float, float] = (3.0, 30.0)
    attenuation_scale: tuple[float, float] = (1.0, 1.8)
    veil: tuple[float, float] = (0.6, 1.6)
    forward_scatter: tuple[float, float] = (0.0, 1.0)
    snow: tuple[float, float] = (0.0, 0.8)
    vignetting: tuple[float, float] = (0.0, 0.5)
    spot_prob: float = 0.25
    spot_power: tuple[float, float] = (0.5, 3.0)
    exposure: tuple[float, float] = (0.30, 0.55)
    low_light_prob: float = 0.15
    noise: tuple[float, float] = (0.002, 0.02)
    jpeg_prob: float = 0.6
    jpeg_quality: tuple[int, int] = (40, 95)
    caustics: tuple[float, float] = (0.0, 0.8)
    ambient: tuple[float, float] = (0.3, 0.6)


#: "untuned" = the first guess (uniform over all types); "default" = tuned against real-dev statistics
PRESETS: dict[str, RandomizationRanges] = {
    "untuned": RandomizationRanges(),
    # tuned on real-dev statistics (see synth.realism): less veiling light and beam attenuation than
    # the first guess (real images have ~3x its per-channel contrast), mostly open-ocean/IB-II water
    "default": RandomizationRanges(
        types={
            "I": 0.8,
            "IA": 1.0,
            "IB": 1.2,
            "II": 1.2,
            "III": 1.0,
            "1C": 0.8,
            "3C": 0.5,
            "5C": 0.3,
            "7C": 0.15,
            "9C": 0.1,
        },
        surface_z=(3.0, 15.0),
        attenuation_scale=(1.0, 1.25),
        veil=(0.1, 0.5),
        forward_scatter=(0.0, 0.5),
        snow=(0.0, 0.4),
        exposure=(0.40, 0.60),
    ),
}


def random_water(rng: np.random.Generator, preset: str | RandomizationRanges = "default", **overrides) -> WaterParams:
    """Draw water/camera parameters for domain randomisation; ``overrides`` fix chosen fields."""
    R = PRESETS[preset] if isinstance(preset, str) else preset
    u = lambda a: float(rng.uniform(*a))  # noqa: E731
    names = list(R.types)
    p = np.asarray([R.types[n] for n in names], float)
    w = WaterParams(
        jerlov=str(rng.choice(names, p=p / p.sum())),
        surface_z=u(R.surface_z),
        attenuation_scale=u(R.attenuation_scale),
        veil=u(R.veil),
        forward_scatter=u(R.forward_scatter),
        snow=u(R.snow),
        vignetting=u(R.vignetting),
        spot_power=u(R.spot_power) if rng.random() < R.spot_prob else 0.0,
        spot_cone_deg=float(rng.uniform(20, 45)),
        exposure=u(R.exposure),
        low_light=float(rng.uniform(0.4, 1.0)) if rng.random() < R.low_light_prob else 0.0,
        noise=u(R.noise),
        jpeg_quality=int(rng.integers(R.jpeg_quality[0], R.jpeg_quality[1] + 1)) if rng.random() < R.jpeg_prob else 0,
        caustics=u(R.caustics),
        sun_elevation_deg=float(rng.uniform(45, 90)),
        sun_azimuth_deg=float(rng.uniform(0, 360)),
        ambient=u(R.ambient),
    )
    return replace(w, **overrides) if overrides else w


# ----------------------------------------------------------------------------------------------
# the degradation pipeline
# ----------------------------------------------------------------------------------------------


def _auto_exposure(lin: np.ndarray, target_srgb: float) -> float:
    lum = lin @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    m = float(np.mean(lum ** (1 / 2.2)))
    return float(np.clip((target_srgb / max(m, 1e-4)) ** 2.2, 0.05, 50.0))


def _vignette(h: int, w: int, strength: float) -> np.ndarray:
    y, x = np.ogrid[0:h, 0:w]
    r2 = ((x - (w - 1) / 2) / (w / 2)) ** 2 + ((y - (h - 1) / 2) / (h / 2)) ** 2
    return (1.0 - strength * 0.5 * r2 * (0.8 + 0.2 * r2)).astype(np.float32)[..., None]


def snow_layer(
    rng: np.random.Generator,
    h: int,
    w: int,
    uv: np.ndarray,
    dist: np.ndarray,
    radius_px: np.ndarray,
    rng_map: np.ndarray,
    optics: Optics,
    brightness: float = 1.0,
) -> np.ndarray:
    """Splat suspended particles (projected at ``uv`` with range ``dist``) occluded by ``rng_map``."""
    out = np.zeros((h, w, 3), np.float32)
    if len(uv) == 0:
        return out
    ui = np.round(uv[:, 0]).astype(int)
    vi = np.round(uv[:, 1]).astype(int)
    ok = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h) & (dist > 0.05)
    ui, vi, dist, radius_px = ui[ok], vi[ok], dist[ok], radius_px[ok]
    ok = dist < rng_map[vi, ui]
    ui, vi, dist, radius_px = ui[ok], vi[ok], dist[ok], radius_px[ok]
    if len(ui) == 0:
        return out
    col = optics.transmission(dist) * (optics.b_inf / max(optics.b_inf.max(), 1e-6) * 0.5 + 0.5)
    col = col * brightness * rng.uniform(0.4, 1.0, (len(ui), 1))
    for lo, hi, sig in ((0, 1.2, 0.6), (1.2, 3.0, 1.6), (3.0, 1e9, 3.5)):
        sel = (radius_px >= lo) & (radius_px < hi)
        if not sel.any():
            continue
        acc = np.zeros((h, w, 3), np.float32)
        np.add.at(acc, (vi[sel], ui[sel]), (col[sel] * (2 * np.pi * sig * sig)).astype(np.float32))
        out += cv2.GaussianBlur(acc, (0, 0), sig)
    return out


@dataclass
class Radiance:
    """Renderer output the water model needs (all ``(H, W, ...)`` float32, linear, in air)."""

    sun: np.ndarray  #: albedo x (sun + sky) shading, (H, W, 3)
    spot: np.ndarray  #: albedo x lamp shading (already with cone and 1/r^2 falloff), (H, W, 3)
    range: np.ndarray  #: line-of-sight range, inf where no hit, (H, W)
    point_z: np.ndarray  #: world z of the hit point (H, W); camera z where no hit
    ray_dir_z: np.ndarray  #: world z component of each unit view ray (H, W)
    lamp_cone: np.ndarray  #: lamp cone weight of each view ray in [0, 1] (H, W)
    hit: np.ndarray  #: bool (H, W)


def clean_image(rad: Radiance, optics: Optics, exposure: float = 0.45) -> np.ndarray:
    """The paired clean image ``J`` (in air, white light; open water as a clear blue) as uint8."""
    lin = rad.sun.copy()
    bg = np.array([0.05, 0.16, 0.30], np.float32) * np.exp(0.6 * rad.ray_dir_z[..., None])
    lin[~rad.hit] = bg[~rad.hit]
    k = _auto_exposure(lin, exposure)
    return (srgb_encode(lin * k) * 255.0 + 0.5).astype(np.uint8)


def degrade(
    rad: Radiance,
    water: WaterParams,
    optics: Optics,
    rng: np.random.Generator,
    snow: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    pixel_scale: float = 1.0,
) -> np.ndarray:
    """The degraded image ``I`` (uint8 RGB) of a render under ``water``.

    ``snow`` is ``(uv (N, 2), range (N,), radius_px (N,))`` of projected particles (the video
    renderer passes temporally coherent ones); ``None`` draws random particles from ``rng``.
    ``pixel_scale`` = image width / 320 scales blur radii.
    """
    h, w = rad.range.shape
    rng_m = np.where(rad.hit, rad.range, np.float32(R_MAX)).astype(np.float32)
    depth_below = np.clip(water.surface_z - rad.point_z, 0.0, None).astype(np.float32)
    direct = rad.sun * optics.direct_map(depth_below, rng_m)
    if water.spot_power > 0:
        direct += rad.spot * optics.direct_map(np.zeros_like(rng_m), np.minimum(2 * rng_m, R_MAX))
    direct[~rad.hit] = 0.0
    if water.forward_scatter > 0:
        sig = max(0.6, 2.5 * water.forward_scatter * pixel_scale)
        blur = cv2.GaussianBlur(direct, (0, 0), sig)
        wgt = (water.forward_scatter * (1.0 - np.exp(-0.08 * water.attenuation_scale * rng_m)))[..., None]
        direct = direct + wgt.astype(np.float32) * (blur - direct)
    back = optics.backscatter_map(rng_m)
    back *= np.exp(rad.ray_dir_z / water.attenuation_scale)[..., None].astype(np.float32)
    img = direct + back
    if water.spot_power > 0:
        glow = 1.0 - np.exp(-np.minimum(rng_m, 6.0)[..., None] * optics.c.mean() * 0.5)
        img += (
            0.006
            * water.spot_power
            * rad.lamp_cone[..., None]
            * glow
            * (optics.b_inf / max(optics.b_inf.sum(), 1e-6) + 0.25)
        ).astype(np.float32)
    if water.snow > 0:
        if snow is None:
            n = int(water.snow * 400 * pixel_scale**2)
            uv = np.column_stack([rng.uniform(0, w, n), rng.uniform(0, h, n)])
            dist = rng.uniform(0.3, 6.0, n)
            rad_px = rng.uniform(0.002, 0.008, n) * (w / 1.2) / dist
            snow = (uv, dist, rad_px)
        bright = float(np.mean(optics.b_inf)) * 6.0 + 0.02 * water.spot_power
        img += snow_layer(rng, h, w, snow[0], snow[1], snow[2], rng_m, optics, bright)
    target = water.exposure * (1.0 - 0.6 * water.low_light)
    k = _auto_exposure(img, target)
    img *= k
    if water.vignetting > 0:
        img *= _vignette(h, w, water.vignetting)
    gain = 1.0 + 4.0 * water.low_light
    sigma = np.sqrt(0.002 * gain * np.clip(img, 0, None) + (water.noise * gain) ** 2)
    img = img + sigma * rng.standard_normal(img.shape, dtype=np.float32)
    out = (srgb_encode(img) * 255.0 + 0.5).astype(np.uint8)
    if water.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(water.jpeg_quality)])
        out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return out

"""The procedural specimens' wood styles: what each looks like (`STYLES`, one line each) and the
numbers that make it (`PARAMS`: growth series, earlywood / latewood profile, colours, ring geometry,
surface texture), read by bake.specimen.procedural. Lengths are px at a width of 1024."""

from __future__ import annotations

from dataclasses import dataclass


STYLES: dict[str, str] = {
    "pine_straight": "Straight-grained pine: wide regular rings, low noise, pale sapwood, orange heartwood.",
    "oak_twisted": "Oak with twisted, wandering grain: irregular rings, open pores and ray flecks.",
    "ash_dense": "Ash with dense rings and strong high-frequency pore noise.",
    "walnut_knotty": "Knotty walnut: dark heartwood, pale sapwood, small dark knots with rings bending round them.",
}


@dataclass(frozen=True)
class Style:
    """One style's numbers (a table row of `PARAMS`)."""

    # growth series, lengths in px at width 1024 (scaled with width / 1024)
    ring_px_pith: float
    ring_px_rim: float
    ring_decay: float  # rings over which the width decays from pith to rim value
    climate_sigma: float  # std of the AR(1) innovations of log ring width
    climate_phi: float  # AR(1) coefficient
    # earlywood / latewood profile
    latewood_frac: float
    latewood_jitter: float
    transition: float  # softness of the earlywood -> latewood transition (ring fraction)
    earlywood_slope: float  # density rise across the earlywood
    latewood_strength_jitter: float
    # colours (sRGB), sap/heart x early/late
    sap_early: tuple[float, float, float]
    sap_late: tuple[float, float, float]
    heart_early: tuple[float, float, float]
    heart_late: tuple[float, float, float]
    heart_frac: float  # heartwood radius / rim radius
    heart_soft_px: float
    # geometry of the rings along the trunk
    wave_amp_px: float  # smooth waviness at the rim
    wave_len_px: float  # typical wavelength along v
    wander_amp_px: float  # low-frequency wandering (twisted grain)
    wander_len_px: float
    pinch_amp_px: float  # short-range irregularity of rings (pinch and swell)
    # surface texture
    streak_amp: float
    streak_sigma_v: float
    fine_amp: float
    pore_amp: float  # ring-porous earlywood pores
    pore_len_px: float
    stain_amp: float  # low-frequency colour variation
    ray_amp: float
    n_knots: int
    width_m: float


PARAMS: dict[str, Style] = {
    "pine_straight": Style(
        ring_px_pith=34.0, ring_px_rim=13.0, ring_decay=9.0, climate_sigma=0.12, climate_phi=0.6,
        latewood_frac=0.30, latewood_jitter=0.04, transition=0.10, earlywood_slope=0.12,
        latewood_strength_jitter=0.10,
        sap_early=(0.91, 0.80, 0.60), sap_late=(0.78, 0.55, 0.31),
        heart_early=(0.86, 0.69, 0.48), heart_late=(0.67, 0.43, 0.24),
        heart_frac=0.55, heart_soft_px=10.0,
        wave_amp_px=5.0, wave_len_px=900.0, wander_amp_px=2.0, wander_len_px=2500.0, pinch_amp_px=0.8,
        streak_amp=0.035, streak_sigma_v=40.0, fine_amp=0.018, pore_amp=0.0, pore_len_px=6.0,
        stain_amp=0.03, ray_amp=0.0, n_knots=0, width_m=0.6,
    ),
    "oak_twisted": Style(
        ring_px_pith=26.0, ring_px_rim=12.0, ring_decay=10.0, climate_sigma=0.28, climate_phi=0.5,
        latewood_frac=0.55, latewood_jitter=0.10, transition=0.18, earlywood_slope=0.2,
        latewood_strength_jitter=0.18,
        sap_early=(0.87, 0.76, 0.58), sap_late=(0.72, 0.57, 0.38),
        heart_early=(0.76, 0.60, 0.41), heart_late=(0.58, 0.42, 0.26),
        heart_frac=0.72, heart_soft_px=14.0,
        wave_amp_px=9.0, wave_len_px=500.0, wander_amp_px=26.0, wander_len_px=1400.0, pinch_amp_px=3.5,
        streak_amp=0.05, streak_sigma_v=22.0, fine_amp=0.025, pore_amp=0.30, pore_len_px=10.0,
        stain_amp=0.05, ray_amp=0.22, n_knots=0, width_m=0.7,
    ),
    "ash_dense": Style(
        ring_px_pith=18.0, ring_px_rim=8.5, ring_decay=12.0, climate_sigma=0.16, climate_phi=0.6,
        latewood_frac=0.55, latewood_jitter=0.06, transition=0.12, earlywood_slope=0.15,
        latewood_strength_jitter=0.12,
        sap_early=(0.93, 0.87, 0.74), sap_late=(0.80, 0.70, 0.54),
        heart_early=(0.84, 0.73, 0.57), heart_late=(0.68, 0.55, 0.38),
        heart_frac=0.50, heart_soft_px=12.0,
        wave_amp_px=4.0, wave_len_px=700.0, wander_amp_px=3.0, wander_len_px=2000.0, pinch_amp_px=1.0,
        streak_amp=0.07, streak_sigma_v=10.0, fine_amp=0.05, pore_amp=0.40, pore_len_px=5.0,
        stain_amp=0.03, ray_amp=0.0, n_knots=0, width_m=0.45,
    ),
    "walnut_knotty": Style(
        ring_px_pith=24.0, ring_px_rim=12.0, ring_decay=10.0, climate_sigma=0.18, climate_phi=0.6,
        latewood_frac=0.35, latewood_jitter=0.06, transition=0.16, earlywood_slope=0.15,
        latewood_strength_jitter=0.15,
        sap_early=(0.82, 0.70, 0.54), sap_late=(0.68, 0.54, 0.39),
        heart_early=(0.50, 0.35, 0.24), heart_late=(0.33, 0.21, 0.13),
        heart_frac=0.76, heart_soft_px=9.0,
        wave_amp_px=6.0, wave_len_px=700.0, wander_amp_px=5.0, wander_len_px=1800.0, pinch_amp_px=1.5,
        streak_amp=0.05, streak_sigma_v=30.0, fine_amp=0.025, pore_amp=0.12, pore_len_px=8.0,
        stain_amp=0.05, ray_amp=0.0, n_knots=4, width_m=0.5,
    ),
}

"""The `[services.sim]` block: what only the simulator knows (physics, contact truth, the camera's true lens,
set-up errors, process noise, the RTDE endpoint). The cell's geometry is the lab_config's `[cell]` block."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from lab_config.blocks import ConfigBlock, check_host
from lab_config.service_block import ServiceConfig
from services.sim.table_materials import TABLE_MATERIALS, MaterialName


class _Block(ConfigBlock):
    pass


class ContactConfig(_Block):
    """How the simulated box really touches the table and the pusher: the truth a real cell has and the lab's
    services never see (the cell's geometry is the `[cell]` block)."""

    table_friction_ratio: float = Field(default=0.4, gt=0, le=2, description="box-table Coulomb friction (facts sheet)")
    pusher_friction_ratio: float = Field(default=0.3, gt=0, le=2, description="pusher-box Coulomb friction (isotropic)")
    support_model: Literal["corners", "uniform"] = Field(
        default="corners",
        description="which parts of the bottom carry the weight: the four corners (a cardboard box standing on its "
        "edges) or uniform pressure over the footprint (a grid of support points)",
    )
    uniform_support_grid: tuple[int, int] = Field(default=(6, 5), description="points along length x width")

    @field_validator("uniform_support_grid")
    @classmethod
    def _grid(cls, value: tuple[int, int]) -> tuple[int, int]:
        if not all(2 <= n <= 20 for n in value):
            raise ValueError(f"2 to 20 points along each side, got {value}")
        return value


class ProcessNoiseConfig(_Block):
    """Push-to-push randomness of a real cell (`process_noise.py`), drawn from `seed`; each part can be switched
    off. The mechanisms follow Yu et al. 2016 (friction differs per material, over the surface and wears over a
    session), Ma et al. 2018 (non-homogeneous friction explains much of the spread of repeated pushes) and Bauza &
    Rodriguez 2017 (the spread depends on contact point and push angle). The sizes are read from or sized to Yu 2016
    (`pushing-noise-facts.md`): `pushlab bench fidelity` runs that paper's repeat protocol on the cell and prints
    its spread beside Table IV's row for `table_material`."""

    seed: int = 11
    table_material: MaterialName = Field(
        default="abs", description="Yu 2016's surface the table stands for: its friction figures and Table IV row"
    )
    friction_field_enabled: bool = True
    friction_field_std_ratio: float | None = Field(
        default=None,
        ge=0,
        le=0.5,
        description="table friction over the surface, relative std; unset: the material's (Yu 2016 V-1, Fig. 3: "
        "abs 0.017 / 0.15 = 11 %)",
    )
    friction_field_correlation_m: float = Field(
        default=0.05, gt=0, description="length over which the table friction changes (assumption: Yu gives none)"
    )
    push_friction_enabled: bool = True
    push_friction_std_ratio: float = Field(
        default=0.05,
        ge=0,
        le=0.5,
        description="table friction redrawn each push, the whole surface alike: relative std (assumption)",
    )
    pusher_friction_enabled: bool = True
    pusher_friction_std_ratio: float = Field(
        default=0.5,
        ge=0,
        le=1.0,
        description="pusher-box friction redrawn each push: relative std, sized with the support pressure so that "
        "Yu 2016's repeat protocol spreads as its Table IV (Yu measured the mean only, 0.25, section IV-A)",
    )
    support_pressure_enabled: bool = True
    support_pressure_std_ratio: float = Field(
        default=0.45,
        ge=0,
        le=0.6,
        description="load per support point redrawn each push, std / mean load: a cardboard box on its edges rocks "
        "onto one diagonal; sized with the pusher friction to Yu 2016 Table IV (no measured figure exists)",
    )
    tip_jitter_enabled: bool = True
    tip_jitter_std_m: float = Field(
        default=0.0001, ge=0, le=0.005, description="pusher tip position per push: UR5 datasheet repeatability 0.1 mm"
    )
    friction_wear_enabled: bool = Field(
        default=False, description="table friction wears as the box slides over it (Yu 2016 V-2, Fig. 4)"
    )
    friction_wear_scale_m: float = Field(
        default=110.0,
        gt=0,
        description="box sliding over which the material's wear is 63 % done. Yu 2016 V-2: 100 scans of a 20 x 40 "
        "cm map at 5 mm lines, most wear in the first (assumed: 20 scans, 32 m under each point); box A's 373 cm2 "
        "over the 20 cm safety zone: 0.3 m per point per metre of box sliding",
    )

    def surface_std_ratio(self) -> float:
        """The friction field's relative std: the configured one or the material's."""
        if self.friction_field_std_ratio is not None:
            return self.friction_field_std_ratio
        return TABLE_MATERIALS[self.table_material].surface_std_ratio


class CameraSensorConfig(_Block):
    """The simulated camera itself (its mounting is the `[cell]` block's): resolution, the true lens (which the
    camera service must find by calibration), frame rate."""

    width_px: int = Field(default=640, gt=0, le=4096)
    height_px: int = Field(default=480, gt=0, le=4096)
    fx_px: float = Field(default=600.0, gt=0, le=20_000)
    fy_px: float = Field(default=600.0, gt=0, le=20_000)
    cx_px: float = Field(default=324.0, ge=0, le=4096, description="true principal point: 4 px off the centre")
    cy_px: float = Field(default=237.0, ge=0, le=4096, description="the camera reports the centre (320, 240)")
    distortion: tuple[float, float, float, float, float] = Field(
        default=(0.06, -0.12, 0.0008, -0.0006, 0.04), description="OpenCV k1 k2 p1 p2 k3 of the real lens"
    )
    frame_rate_hz: float = Field(
        default=5.0, ge=0, le=60, description="frames per wall-clock second (at any real-time factor); 0 = on request"
    )
    encoding: Literal["jpeg", "png", "rgb8"] = Field(
        default="jpeg",
        description="as the camera delivers frames: the Kinect v2 (thesis 4) sends its colour stream JPEG-compressed; "
        "jpeg encodes in 0.7 ms, png (lossless) 18 ms for 470 KB of noisy pixels",
    )
    jpeg_quality_percent: int = Field(default=90, ge=50, le=100, description="90: ~40 KB per 640x480 frame")

    @field_validator("distortion")
    @classmethod
    def _lens(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if any(abs(k) > 10 for k in value):
            raise ValueError("coefficients of a real lens are within +-10")
        return value


class ErrorConfig(_Block):
    """Real-world errors (thesis 4.2, 5.1), drawn once per session from `seed` (the cell as it was set up)."""

    seed: int = 7
    camera_offset_position_std_m: float = Field(default=0.01, ge=0, le=0.1, description="true camera pose vs nominal")
    camera_offset_rotation_std_rad: float = Field(default=0.01, ge=0, le=0.2)
    lens_distortion_enabled: bool = True
    pixel_noise_std_levels: float = Field(default=2.0, ge=0, le=64, description="Gaussian noise, 0-255 levels")
    blur_sigma_px: float = Field(default=0.6, ge=0, le=10)
    pusher_offset_std_m: float = Field(default=0.0015, ge=0, le=0.01, description="tool tip vs its TCP model")
    tag_position_error_std_m: float = Field(default=0.0005, ge=0, le=0.01, description="box tag glued slightly off")
    tag_rotation_error_std_rad: float = Field(default=0.003, ge=0, le=0.2)
    bundle_tag_position_error_std_m: float = Field(
        default=0.0002, ge=0, le=0.01, description="mount-plate tags: printed and measured precisely (thesis 4.2)"
    )


class RtdeConfig(_Block):
    host: str = Field(default="127.0.0.2", description="each simulated robot binds its own loopback address")

    @field_validator("host")
    @classmethod
    def _host(cls, value: str) -> str:
        return check_host(value)

    rtde_port: int = Field(default=30004, gt=0, lt=65536)
    dashboard_port: int = Field(default=29999, gt=0, lt=65536)
    script_port: int = Field(default=30003, gt=0, lt=65536)
    controller_version: str = Field(
        default="3.15.8.106339",
        pattern=r"^\d+\.\d+\.\d+\.\d+$",
        description="3.x: CB3 at 125 Hz; 5.x: 500 Hz",
    )
    # The RTDE watchdog is the program's, as on a UR: armed only by URScript rtde_set_watchdog (ur_rtde:
    # setWatchdog(min_frequency) arms it, kickWatchdog() and every command feed it); its period is the client's.
    watchdog_decel_rad_s2: float = Field(
        default=10.0, gt=0, le=40, description="joint deceleration of the watchdog's stop (ur_rtde's stop default)"
    )
    stop_on_client_disconnect: bool = Field(
        default=False,
        description="NOT a UR behaviour (a UR keeps the program running on the last inputs): true stops the arm and "
        "the program when the client holding the command register disconnects while the arm moves",
    )


class SimConfig(ServiceConfig):
    real_time_factor_ratio: float = Field(
        default=1.0, ge=0, le=1000, description="1 = real time, N = faster, 0 = flat out while the arm moves"
    )
    physics_timestep_s: float = Field(default=0.002, gt=0, le=0.01, description="facts sheet: 2 ms")
    contact: ContactConfig = ContactConfig()
    camera: CameraSensorConfig = CameraSensorConfig()
    errors: ErrorConfig = ErrorConfig()
    noise: ProcessNoiseConfig = ProcessNoiseConfig()
    rtde: RtdeConfig = RtdeConfig()
    ground_truth_rate_hz: float = Field(default=10.0, gt=0, le=1000)
    obstacles_on_table: bool = Field(
        default=True,
        description="false: the [cell] obstacles start off the table (a person puts them there later: "
        "sim/place_obstacles), e.g. while the explorer pushes where they will stand",
    )


CONFIG_MODEL = SimConfig

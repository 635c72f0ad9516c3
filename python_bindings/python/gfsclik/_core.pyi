# Type stubs of the native module gfsclik._core, checked against the built module by
# `python -m mypy.stubtest gfsclik._core` in the test suite.

from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str
ENV_VERSION: str
FITNESS_VERSION: str
GENOME_LEN: int
OPTIMIZER_ABI_VERSION: int

class GfsClikError(Exception): ...
class ConfigError(GfsClikError): ...
class GenomeError(GfsClikError): ...
class ActionError(GfsClikError): ...
class ResetNeeded(GfsClikError): ...
class OptimizerError(GfsClikError): ...
class PluginError(OptimizerError): ...

# ===== model (Arm, Genome, simulate, evaluate_batch) =====================================

# ===== end model =========================================================================



# ===== envs (the single environments' native cores) ======================================

from typing import final as _envs_final

_RenderData = tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    float,
    float,
    float,
]

@_envs_final
class GenomeEnvCore:
    obs_dim: int
    action_dim: int
    def __new__(
        cls,
        config_json: Optional[str] = None,
        scenario: str = "train",
        reward: str = "neg_j",
        record_trace: bool = False,
    ) -> GenomeEnvCore: ...
    @property
    def scenario(self) -> str: ...
    @property
    def reward(self) -> str: ...
    @property
    def record_trace(self) -> bool: ...
    @property
    def observation_bounds(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def scenario_name(self) -> Optional[str]: ...
    def reset(
        self, seed: Optional[int] = None, scenario: Optional[str] = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, action: Any
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render_data(self) -> Optional[_RenderData]: ...

@_envs_final
class ScheduleEnvCore:
    obs_dim: int
    action_dim: int
    def __new__(
        cls,
        config_json: Optional[str] = None,
        scenario: str = "train",
        decision_interval_steps: int = 1,
        end_on_violation: bool = True,
        record_path: bool = False,
        normalize_actions: bool = False,
    ) -> ScheduleEnvCore: ...
    @property
    def action_range(self) -> tuple[float, float]: ...
    @property
    def normalize_actions(self) -> bool: ...
    @property
    def action_bounds(self) -> tuple[float, float]: ...
    @property
    def decision_interval_steps(self) -> int: ...
    @property
    def end_on_violation(self) -> bool: ...
    @property
    def scenario(self) -> str: ...
    @property
    def record_path(self) -> bool: ...
    @property
    def observation_bounds(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def scenario_name(self) -> Optional[str]: ...
    @property
    def episode_decisions(self) -> Optional[int]: ...
    def reset(
        self, seed: Optional[int] = None, scenario: Optional[str] = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, action: Any
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render_data(self) -> Optional[_RenderData]: ...

# ===== end envs ==========================================================================



# ===== vector (the native vector environments) ===========================================

# ===== end vector ========================================================================



# ===== optimizer (optimizer plugins) =====================================================

# ===== end optimizer =====================================================================

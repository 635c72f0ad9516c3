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
        normalize_actions: bool = True,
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

from typing import final as _vector_final

@_vector_final
class GenomeVectorCore:
    def __new__(
        cls,
        num_envs: int,
        scenario: Optional[Any] = None,
        reward: str = "neg_j",
        config: Optional[str] = None,
        autoreset: str = "next_step",
    ) -> GenomeVectorCore: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def action_range(self) -> tuple[float, float]: ...
    @property
    def autoreset(self) -> str: ...
    def reset(
        self, seeds: Optional[Sequence[Optional[int]]] = None, mask: Optional[Sequence[bool]] = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: Any
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
        list[tuple[int, dict[str, Any], Optional[npt.NDArray[np.float32]]]],
    ]: ...
    def scenarios(self) -> list[Optional[str]]: ...

@_vector_final
class ScheduleVectorCore:
    def __new__(
        cls,
        num_envs: int,
        scenario: Optional[Any] = None,
        decision_interval: int = 1,
        end_on_violation: bool = True,
        config: Optional[str] = None,
        autoreset: str = "next_step",
        normalize_actions: bool = True,
    ) -> ScheduleVectorCore: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def action_bounds(self) -> tuple[float, float]: ...
    @property
    def autoreset(self) -> str: ...
    def reset(
        self, seeds: Optional[Sequence[Optional[int]]] = None, mask: Optional[Sequence[bool]] = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: Any
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
        list[tuple[int, dict[str, Any], Optional[npt.NDArray[np.float32]]]],
    ]: ...
    def scenarios(self) -> list[Optional[str]]: ...

# ===== end vector ========================================================================



# ===== optimizer (optimizer plugins) =====================================================

from typing_extensions import final

PLUGIN_PATH_ENV: str

@final
class OptimizerCore:
    def __new__(
        cls,
        name_or_path: str,
        lower: Any,
        upper: Any,
        integer: Optional[Any] = None,
        seed: int = 0,
        config_json: Optional[str] = None,
        plugin_paths: Optional[Sequence[str]] = None,
    ) -> OptimizerCore: ...
    def ask(self) -> npt.NDArray[np.float64]: ...
    def tell(self, fitness: Any) -> None: ...
    def status(self) -> dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def path(self) -> Optional[str]: ...
    @property
    def abi_version(self) -> int: ...
    @property
    def dimension(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def default_config(self) -> dict[str, Any]: ...
    @property
    def config(self) -> dict[str, Any]: ...
    @property
    def finished(self) -> bool: ...
    @property
    def pending(self) -> Optional[int]: ...
    @property
    def batches(self) -> int: ...
    @property
    def lower(self) -> npt.NDArray[np.float64]: ...
    @property
    def upper(self) -> npt.NDArray[np.float64]: ...
    @property
    def integer(self) -> npt.NDArray[np.bool_]: ...

def available_optimizers(plugin_paths: Optional[Sequence[str]] = None) -> list[dict[str, Any]]: ...
def genome_space() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...

# ===== end optimizer =====================================================================

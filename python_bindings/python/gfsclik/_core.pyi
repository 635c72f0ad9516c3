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

# ===== end envs ==========================================================================



# ===== vector (the native vector environments) ===========================================

# ===== end vector ========================================================================



# ===== optimizer (optimizer plugins) =====================================================

# ===== end optimizer =====================================================================

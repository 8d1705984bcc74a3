"""Tissue finite-element core and cutting model: tissue-on-bone cross-section in (y, z),
generalized plane strain, B-bar Q4 elements, Prony viscoelastic tissue, rigid-blade frictional
contact (docs/fe_core.md); cutting along the mid-plane with an edge process zone
(docs/cutting.md).

Public API::

    from envs.tissue import TissueConfig, BladeConfig, TissueModel
    model = TissueModel(TissueConfig())
    res = model.step(0.01, pose=(y, z), velocity=(v_x, v_y, v_z))   # StepResult
    model = TissueModel(pressing_config(blade=BladeConfig(kind="punch")))  # pressing/sliding mesh
    model = TissueModel(cutting_config("default"))                         # cuttable scene
"""

from envs.tissue.config import BladeConfig, FractureConfig, TissueConfig, pressing_config
from envs.tissue.contact import ContactConvergenceError
from envs.tissue.mesh import BONE, TISSUE, Mesh
from envs.tissue.model import Energies, ModelState, StepResult, TissueModel, build_mesh
from envs.tissue.presets import FIDELITIES, cutting_config

__all__ = ["BladeConfig", "FractureConfig", "TissueConfig", "TissueModel", "StepResult",
           "Energies", "ModelState", "ContactConvergenceError", "Mesh", "TISSUE", "BONE",
           "build_mesh", "pressing_config", "cutting_config", "FIDELITIES"]

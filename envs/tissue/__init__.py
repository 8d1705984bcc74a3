"""Tissue finite-element core: tissue-on-bone cross-section in (y, z), generalized plane strain,
B-bar Q4 elements, Prony viscoelastic tissue, rigid-blade frictional contact (see docs/fe_core.md).

Public API::

    from envs.tissue import TissueConfig, BladeConfig, TissueModel
    model = TissueModel(TissueConfig())
    res = model.step(0.01, pose=(y, z), velocity=(v_x, v_y, v_z))   # StepResult
    model = TissueModel(pressing_config(blade=BladeConfig(kind="punch")))  # pressing/sliding mesh
"""

from envs.tissue.config import BladeConfig, TissueConfig, pressing_config
from envs.tissue.contact import ContactConvergenceError
from envs.tissue.mesh import BONE, TISSUE, Mesh
from envs.tissue.model import Energies, ModelState, StepResult, TissueModel, build_mesh

__all__ = ["BladeConfig", "TissueConfig", "TissueModel", "StepResult", "Energies", "ModelState",
           "ContactConvergenceError", "Mesh", "TISSUE", "BONE", "build_mesh", "pressing_config"]

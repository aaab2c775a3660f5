"""Scripted experts: perception -> planning -> task sequencers built on the Armlab pipeline.

They see only what a real arm sees (camera frames and joint state); ``OraclePerception`` (true poses) exists for
ablations only.
"""

from scripted_experts.expert import ExpertConfig, PickPlace, ScriptedExpert, Strategy
from scripted_experts.perception import CameraPerception, OraclePerception, SimCamera

__all__ = ["CameraPerception", "ExpertConfig", "OraclePerception", "PickPlace", "ScriptedExpert", "SimCamera",
           "Strategy"]

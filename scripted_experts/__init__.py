"""Scripted experts: perception -> planning -> task sequencers built on the Armlab pipeline.

The experts see only what a real arm sees (camera frames and joint state). The sequencers arrive with the
tasks/expert issue; this package currently holds nothing else.
"""

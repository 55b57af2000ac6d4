"""The onboard side: what runs on a vehicle (the policy runtime, the decider, the agent).

Kept light on purpose: importing this package does not import torch. Import what you need from
its modules: the policy runtime from :mod:`uavfleet.onboard.runtime` (the one flight module that
imports torch), cards and ``PolicyError`` from the torch-free :mod:`uavfleet.core.card`.
"""

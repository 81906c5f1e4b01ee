"""Typed, validated configuration shared by the daemon and the plant emulator.

YAML files are parsed into frozen dataclasses at start-up (:mod:`config.loader`); the vehicle
description that both sides read lives in :mod:`config.vehicle`.
"""

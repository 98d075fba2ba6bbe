"""Scenario configuration: the schema (frozen dataclasses) and the strict TOML loader."""

from twin.config.loader import from_dict, load_toml
from twin.config.schema import (
    SCHEMA_VERSION,
    AcquisitionConfig,
    ArmConfig,
    LayoutConfig,
    LightConfig,
    MSConfig,
    PlantConfig,
    RGBDConfig,
    Scenario,
    SensorsConfig,
    UGVConfig,
)


def load_scenario(path: str) -> Scenario:
    """Load and validate a scenario TOML file."""
    return load_toml(Scenario, path)


__all__ = [
    "SCHEMA_VERSION",
    "AcquisitionConfig",
    "ArmConfig",
    "LayoutConfig",
    "LightConfig",
    "MSConfig",
    "PlantConfig",
    "RGBDConfig",
    "Scenario",
    "SensorsConfig",
    "UGVConfig",
    "from_dict",
    "load_scenario",
    "load_toml",
]

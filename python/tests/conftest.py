"""Shared fixtures: the repository's shipped robots and scenarios."""

import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def robots(root):
    return root / "scenarios" / "robots"


@pytest.fixture(scope="session")
def scenarios(root):
    return root / "scenarios"

"""Orchestration: the jobs behind the CLI (scene, render, acquire, bench)."""

"""The package version, kept below every module that reports it (benchmarks, report, cli)."""

__all__ = []

__version__ = '0.1.0'

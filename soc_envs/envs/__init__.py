"""Adapters over :mod:`soc_envs.core`: PettingZoo parallel envs, their AEC views, flat Gymnasium views."""

#!/usr/bin/env python3
"""Prints one CSV row per verender stats file: label, frames, time_ms median/min/max/mean, cpu_ms median,
local rays per pixel mean, holes filled.

usage: summarize_stats.py LABEL=stats.json [LABEL=stats.json ...]
"""
import json
import sys

print("label,frames,time_ms_median,time_ms_min,time_ms_max,time_ms_mean,cpu_ms_median,local_rays_per_pixel,holes_filled")
for arg in sys.argv[1:]:
    label, path = arg.split("=", 1)
    d = json.load(open(path))
    s = d["summary"]
    holes = sum(f.get("holes_filled", 0) for f in d["frames"])
    print("%s,%d,%.2f,%.2f,%.2f,%.2f,%.2f,%.3f,%d" % (
        label, s["frames"], s["time_ms"]["median"], s["time_ms"]["min"], s["time_ms"]["max"], s["time_ms"]["mean"],
        s["cpu_ms"]["median"], s["local_rays_per_pixel"]["mean"], holes))

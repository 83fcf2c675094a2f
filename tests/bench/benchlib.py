"""Helpers shared by run_benchmarks.sh's Python steps."""
import os
import re


def gnu_time(path):
    """Wall time, peak RSS and CPU time from a GNU `time -v` report."""
    t = open(path).read()
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", t).group(1)
    s = 0.0
    for part in wall.split(":"):
        s = s * 60 + float(part)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1)) * 1024
    user = float(re.search(r"User time \(seconds\): (\S+)", t).group(1))
    syst = float(re.search(r"System time \(seconds\): (\S+)", t).group(1))
    return {"wall_s": s, "peak_rss_bytes": rss, "cpu_s": user + syst}


def file_bytes(path, sidecars=("-wal", ".ovr")):
    """A file's size with its sidecars (an SQLite WAL, GDAL's external overviews)."""
    return sum(os.path.getsize(path + s) for s in ("",) + tuple(sidecars) if os.path.exists(path + s))

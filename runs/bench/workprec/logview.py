"""The -log_view CSV (-log_view :FILE:ascii_csv) of a grit run: each event's time in one stage."""
import collections
import csv


def stage_times(path, stage="Run"):
    """{event: its largest time over the ranks (s)} in the stage; "summary" is the stage's own time"""
    tm = collections.defaultdict(float)
    with open(path) as f:
        for r in csv.reader(f):
            if len(r) > 4 and r[0] == stage:
                tm[r[1]] = max(tm[r[1]], float(r[4]))
    return tm

"""Shared by the benchmark scripts: print a result as JSON and optionally save it."""

import json


def report(result: dict, output=None) -> int:
    text = json.dumps(result, indent=2)
    print(text)
    if output:
        output.write_text(text + "\n")
    return 0

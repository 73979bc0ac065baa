"""The machine a benchmark ran on, for the record beside its figures: the peer ratios of
issue 9 moved by a third between two VM hosts of the same size."""

import os


def describe() -> str:
    """CPU model name, family and model numbers, nominal MHz and CPU count (Linux; other
    systems get what `os` knows)."""
    info: "dict[str, str]" = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                info.setdefault(key.strip(), value.strip())
    except OSError:
        return f"unknown CPU, {os.cpu_count()} CPUs"
    return (f"{info.get('model name', 'unknown CPU')}, family {info.get('cpu family', '?')} "
            f"model {info.get('model', '?')}, {info.get('cpu MHz', '?')} MHz, {os.cpu_count()} CPUs")

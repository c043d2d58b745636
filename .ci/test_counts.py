"""
Print the reruns and skips of a test run from the counts file conftest.py wrote.

Usage: ``python .ci/test_counts.py COUNTS.json``. Always exits 0: the exit status of CI is
that of ``make test``; this only reports.
"""
import json
import sys


def main(path: str) -> None:
    """Print the counts of ``path``, or say that the test run wrote none."""
    try:
        with open(path) as f:
            counts = json.load(f)
    except (OSError, ValueError) as exc:
        print(f'test counts: none ({path}: {exc}); pytest did not finish')
        return
    print(f"test counts: {counts['passed']} passed, {counts['failed']} failed, "
          f"{counts['errors']} errors, {counts['skipped']} skipped, "
          f"{counts['reruns']} reruns")
    for line in counts['rerun_tests']:
        print(f'  rerun: {line}')
    for line in counts['skipped_tests']:
        print(f'  skipped: {line}')


if __name__ == '__main__':
    main(sys.argv[1])

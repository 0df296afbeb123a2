"""`python -m silcsim.config [--write docs/config.md]`: print or write the key reference."""
import sys

from .schema import schema_markdown


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = schema_markdown()
    if argv[:1] == ["--write"] and len(argv) == 2:
        with open(argv[1], "w", encoding="utf-8") as fh:
            fh.write(text)
        return 0
    if argv:
        print("usage: python -m silcsim.config [--write PATH]", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

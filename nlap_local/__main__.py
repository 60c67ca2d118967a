"""Entry point for `python -m nlap_local`."""

from nlap_local.cli import main

if __name__ == "__main__":
    main()

"""`python -m bake`: the woodbake command line."""

from bake.app.cli import main

if __name__ == "__main__":
    main()

"""The unwrap stage: fast charts packed by xatlas, or xatlas charting in a child process, and the checks that keep or refuse a mesh's own UVs."""

# owned by the format work

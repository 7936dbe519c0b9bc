"""The applications: the command line (cli, commands), offscreen video (render,
replay) and the benchmarks (bench, bench_kernels)."""

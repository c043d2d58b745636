"""
Benchmarks and the soak of the smart_beam node suite (they import the nodes, never back).

``python -m smart_beam_bench.bench_ros``: real-time and lock-step figures of the three
nodes beside the machine's own baselines; ``python -m smart_beam_bench.soak``: memory,
drift and gaps over a long real-time run; ``python -m smart_beam_bench.bench_dead_reader``:
what a stopped reader costs a reliable writer.
"""

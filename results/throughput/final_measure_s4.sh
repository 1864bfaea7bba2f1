#!/usr/bin/env bash
cd /work/main
echo "load $(cat /proc/loadavg)"
for rep in 1 2; do
  for b in a78c490 e60c24a; do
    echo "{\"binary\": \"$b\", \"rep\": $rep, \"bench_sac\": $(/work/bin/rpsa-$b bench sac --json --engines fused,burn --threads 1,2 --rounds 2)}"
  done
done | tee results/throughput/pair5_bench_sac.jsonl
OUT=results/throughput/pair5 results/throughput/pair.sh /work/bin/rpsa-e60c24a | tee results/throughput/pair5.jsonl
echo "load $(cat /proc/loadavg)"

#!/usr/bin/env sh
# Prints the README's result tables from the run folders in results/ (run from the repository root).
set -e
R=results/eval
ORDER="human pdm_closed_mpc pdm_closed diffe2e diffusiondrive transfuser ego_status_mlp constant_velocity"
# the headline protocol trains 10 epochs (runs AGENT-sN-e10-test); the real splits are scored with the
# shipped checkpoints (AGENT-SPLIT)
runs() {
  for a in $ORDER; do
    ls -d "$R/$a-$1" 2>/dev/null || true
    if [ "$1" = test ]; then ls -d "$R/$a"-s[0-9]-e10-test 2>/dev/null || true
    else ls -d "$R/$a"-s[0-9]-"$1" 2>/dev/null || true; fi
  done
}
for split in test real-nuscenes real-ngsim; do
  echo "### $split"; echo
  navsim-lite report table $(runs "$split") --seeds-group-by agent; echo
done
paired() { navsim-lite report table "$@" --seeds-group-by agent | sed -n '/^| comparison/,/^Per-token/p'; echo; }
pairs() {
  paired "$@" --paired diffe2e diffusiondrive
  paired "$@" --paired diffe2e transfuser
  paired "$@" --paired diffusiondrive transfuser
  paired "$@" "$R/ego_status_mlp-test" --paired transfuser ego_status_mlp
  paired "$@" "$R/ego_status_mlp-test" --paired diffe2e ego_status_mlp
}
echo "### paired (test)"; echo
pairs "$R"/*-s[0-9]-e10-test
echo "### training length: 5 epochs (test)"; echo
navsim-lite report table "$R/ego_status_mlp-test" "$R"/*-s[0-9]-test --seeds-group-by agent; echo
pairs "$R"/*-s[0-9]-test
echo "### diffe2e inference ablations (test)"; echo
navsim-lite report table "$R/diffe2e-s0-test" results/ablation/diffe2e-s0-*; echo
echo "### diffusiondrive inference ablations (test, seed 0)"; echo
navsim-lite report table "$R/diffusiondrive-s0-test" results/ablation/diffusiondrive-s0-*; echo
# training ablations of one seed: the table, then one paired row per ablation against the agent's seed-0
# run (header once)
training_ablations() {
  base=$1
  echo "### $base training ablations, one seed (test)"; echo
  ablations=$(ls -d "$R/$base"-s0-*-test | grep -v -- '-e10-test$')
  navsim-lite report table "$R/$base-s0-test" $ablations
  echo
  header=yes
  for ablation in $ablations; do
    name=$(basename "$ablation")
    rows=$(navsim-lite report table "$R/$base-s0-test" "$ablation" \
      --paired "$base ($name)" "$base ($base-s0-test)" | sed -n '/^| comparison/,/^$/p' | sed '/^$/d')
    if [ $header = yes ]; then echo "$rows"; header=no; else echo "$rows" | tail -n +3; fi
  done
  echo
}
training_ablations diffe2e
training_ablations diffusiondrive
echo "### diffe2e without the GRU read-out, three seeds (test)"; echo
navsim-lite report table "$R"/diffe2e-s[0-9]-nogru-test --seeds-group-by agent; echo
header=yes
for seed in 0 1 2; do
  rows=$(navsim-lite report table "$R/diffe2e-s$seed-test" "$R/diffe2e-s$seed-nogru-test" \
    --paired "diffe2e (diffe2e-s$seed-nogru-test)" "diffe2e (diffe2e-s$seed-test)" | sed -n '/^| comparison/,/^$/p' | sed '/^$/d')
  if [ $header = yes ]; then echo "$rows"; header=no; else echo "$rows" | tail -n +3; fi
done
echo

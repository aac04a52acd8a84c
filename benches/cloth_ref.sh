#!/usr/bin/env bash
# The runtime's grid force against an outside, hand-written program of the same energy
# (`cloth_ref`), side by side on this machine: frechet in a default build (`cargo bench`, no
# target-cpu flags, what a user's `cargo build --release` gives), cloth_ref as its README says
# (native CPU). Rounds alternate the two programs, so that drift of the machine's speed falls on
# both; the table takes each one's fastest median over the rounds.
#
#   benches/cloth_ref.sh CLOTH_REF_DIR [ROUNDS] [SIZES]
#
# CLOTH_REF_DIR is the baseline's source folder; ROUNDS defaults to 3, SIZES to 64,256,1024.
# frechet is timed twice: `internal_force` (force and energy) and `internal_force_only` (the
# force alone, as the baseline's timed evaluation).
# The project does not need the baseline to build or test: only this script does.
set -euo pipefail
cd "$(dirname "$0")/.."
ref=${1:?usage: benches/cloth_ref.sh CLOTH_REF_DIR [ROUNDS] [SIZES]}
rounds=${2:-3}
sizes=${3:-64,256,1024}
target=$(mktemp -d)
log=$(mktemp)
trap 'rm -rf "$target" "$log"' EXIT

cargo bench --quiet --bench cloth_ref_scene --no-run
(cd "$ref" && cargo build --release --quiet --target-dir "$target")
ours=$(ls -t target/release/deps/cloth_ref_scene-* | grep -v '\.d$' | head -1)
theirs=$target/release/cloth_ref

for round in $(seq "$rounds"); do
    echo "round $round of $rounds" >&2
    "$ours" --bench "$sizes" | grep '^RESULT' >>"$log"
    "$theirs" all "$sizes" | grep '^RESULT' >>"$log"
done

# RESULT <program> N=<n> E=<e> sumabsF=<f> sec=<s> reps=<r>
awk '
function field(s,    kv) { split(s, kv, "="); return kv[2] }
{
    prog = $2; n = field($3); e = field($4); f = field($5); s = field($6)
    key = prog " " n
    if (!(key in best) || s < best[key]) best[key] = s
    energy[key] = e; force[key] = f; sizes[n] = 1
}
END {
    print "| N | threads | frechet (s) | force only (s) | cloth_ref (s) | frechet / cloth_ref | force only / cloth_ref | E: frechet, cloth_ref | sum |F|: frechet, cloth_ref |"
    print "|---|---|---|---|---|---|---|---|---|"
    for (n in sizes) {
        split("serial rayon2", kinds, " ")
        for (k = 1; k <= 2; k++) {
            a = "frechet_" kinds[k] " " n; o = "frechet_force_only_" kinds[k] " " n; b = "rust_" kinds[k] " " n
            if (!(a in best) || !(o in best) || !(b in best)) continue
            printf "| %s | %d | %.3e | %.3e | %.3e | %.2f | %.2f | %s, %s | %s, %s |\n", n, k, best[a], best[o], best[b], best[a] / best[b], best[o] / best[b], energy[a], energy[b], force[a], force[b]
        }
    }
}' "$log" | sort -t'|' -k2,2n -k3,3n

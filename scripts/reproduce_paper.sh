#!/usr/bin/env bash
# Trains and evaluates every experiment of the paper's tables, in dependency order, and writes
# OUT/tables.md: one Markdown table per paper table, ours beside the paper's numbers, with the
# device, the date and the wall time (train + eval) of each row.
#
#   bash scripts/reproduce_paper.sh --s3dis ROOT --semantic-kitti ROOT --kitti-tracking ROOT \
#       --modelnet40 ROOT [--out DIR] [--max-steps N] [--device D] [--only NAMES] \
#       [--set [NAME:]PATH=VALUE]... [--eval-set [NAME:]PATH=VALUE]...
#
# Each ROOT is the folder the experiment files name (or the folder holding it):
#   --s3dis           .../Stanford3dDataset_v1.2_Aligned_Version   (configs/s3dis.ron)
#   --semantic-kitti  .../dataset, holding sequences/               (configs/driving*.ron)
#   --kitti-tracking  .../training, holding velodyne/ oxts/ ...     (configs/lidar_flow*.ron)
#   --modelnet40      .../ModelNet40, one folder per class          (configs/modelnet40.ron)
# A root not given, or not there, skips the experiments that need it, with a notice.
#
# Order: s3dis; driving, driving_pointnet, driving_fcn, then driving_fcn_pccn (from the
# driving_fcn run); lidar_flow_fcn, then lidar_flow (from the lidar_flow_fcn run); modelnet40.
# Run folders: OUT/<name> (default OUT: checkpoints/paper); logs OUT/<name>/{train,eval}.log;
# the test split's scores OUT/<name>/test.json (pccn-eval --json); dataset caches OUT/cache.
#
# Run again, it resumes: a row whose test.json exists is kept as it is; a run folder with
# checkpoints continues with pccn-train --resume (a finished run then has nothing to train) and
# is evaluated. --max-steps N passes --steps N to pccn-train (N optimiser steps in all, resumed
# ones included: a run already at N steps is not trained further).
#
# --only NAMES: only these experiments (comma-separated); a run they start from must exist.
# --set [NAME:]PATH=VALUE: passed to pccn-train (and pccn-eval) as --set PATH=VALUE, for every
#   experiment or only those NAME matches (a shell pattern: driving*:training.batch_size=2);
#   recorded in the run, so a rerun must give the same ones.
# --eval-set [NAME:]PATH=VALUE: passed to pccn-eval only (e.g. fewer test scans).
# --device D: pccn-train's and pccn-eval's --device (default: the experiment's, flex).
# Binaries: $PCCN_BIN, else ${CARGO_TARGET_DIR:-target}/release (cargo build --release --bins).
set -uo pipefail

usage() {
    sed -n '2,/^set -uo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
    exit "${1:-0}"
}

caller_dir="$PWD"
repo="$(cd "$(dirname "$0")/.." && pwd)"
absolute() { case "$1" in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$caller_dir/$1" ;; esac; }

declare -A root=()
out=""
max_steps=""
device=""
only=""
sets=()
eval_sets=()
while [ $# -gt 0 ]; do
    case "$1" in
        --s3dis | --semantic-kitti | --kitti-tracking | --modelnet40)
            [ $# -ge 2 ] || { echo "reproduce_paper.sh: $1 needs a folder" >&2; exit 2; }
            root["${1#--}"]="$(absolute "$2")"
            shift 2
            ;;
        --out) out="$(absolute "${2:?--out needs a folder}")"; shift 2 ;;
        --max-steps) max_steps="${2:?--max-steps needs a number}"; shift 2 ;;
        --device) device="${2:?--device needs a device}"; shift 2 ;;
        --only) only="${2:?--only needs names}"; shift 2 ;;
        --set) sets+=("${2:?--set needs [NAME:]PATH=VALUE}"); shift 2 ;;
        --eval-set) eval_sets+=("${2:?--eval-set needs [NAME:]PATH=VALUE}"); shift 2 ;;
        -h | --help) usage 0 ;;
        *) echo "reproduce_paper.sh: unknown argument \`$1\` (--help lists them)" >&2; exit 2 ;;
    esac
done
case "$max_steps" in '' | *[!0-9]* | 0) [ -z "$max_steps" ] || { echo "reproduce_paper.sh: --max-steps must be a positive number, got \`$max_steps\`" >&2; exit 2; } ;; esac

if [ -n "${PCCN_BIN:-}" ]; then
    bin="$(absolute "$PCCN_BIN")"
elif [ -n "${CARGO_TARGET_DIR:-}" ]; then
    bin="$(absolute "$CARGO_TARGET_DIR")/release"
else
    bin="$repo/target/release"
fi
for tool in pccn-train pccn-eval; do
    [ -x "$bin/$tool" ] || { echo "reproduce_paper.sh: no $bin/$tool: build it (cargo build --release --bins) or set PCCN_BIN" >&2; exit 2; }
done
command -v python3 >/dev/null || { echo "reproduce_paper.sh: python3 is needed to read the scores and write the tables" >&2; exit 2; }

cd "$repo" || exit 2
out="${out:-$repo/checkpoints/paper}"
mkdir -p "$out" || exit 2

experiments=(s3dis driving driving_pointnet driving_fcn driving_fcn_pccn lidar_flow_fcn lidar_flow modelnet40)
declare -A needs=(
    [s3dis]=s3dis [driving]=semantic-kitti [driving_pointnet]=semantic-kitti [driving_fcn]=semantic-kitti
    [driving_fcn_pccn]=semantic-kitti [lidar_flow_fcn]=kitti-tracking [lidar_flow]=kitti-tracking [modelnet40]=modelnet40
)
declare -A starts_from=([driving_fcn_pccn]=driving_fcn [lidar_flow]=lidar_flow_fcn)
if [ -n "$only" ]; then
    for name in ${only//,/ }; do
        [ -n "${needs[$name]:-}" ] || { echo "reproduce_paper.sh: --only: no experiment \`$name\` (one of: ${experiments[*]})" >&2; exit 2; }
    done
fi

# A root as the experiment files name it: the folder itself, or the one inside it that the
# download unpacks (Stanford3dDataset_v1.2_Aligned_Version, dataset, training, ModelNet40).
declare -A data=()
for key in s3dis semantic-kitti kitti-tracking modelnet40; do
    given="${root[$key]:-}"
    [ -n "$given" ] || continue
    case "$key" in
        s3dis) inner="Stanford3dDataset_v1.2_Aligned_Version"; here() { ls -d "$1"/Area_* >/dev/null 2>&1; } ;;
        semantic-kitti) inner="dataset"; here() { [ -d "$1/sequences" ]; } ;;
        kitti-tracking) inner="training"; here() { [ -d "$1/velodyne" ]; } ;;
        modelnet40) inner="ModelNet40"; here() { ls -d "$1"/*/train >/dev/null 2>&1; } ;;
    esac
    if here "$given"; then
        data[$key]="$given"
    elif here "$given/$inner"; then
        data[$key]="$given/$inner"
    else
        echo "notice: --$key $given holds no $key layout (nor $inner/ with one); its experiments are skipped" >&2
    fi
done

# A RON string of a path.
ron_string() { local s="${1//\\/\\\\}"; printf '"%s"' "${s//\"/\\\"}"; }

# The --set arguments of `name` from a list of [NAME:]PATH=VALUE.
settings_for() {
    local name="$1"; shift
    local s target
    for s in "$@"; do
        target="${s%%=*}"
        if [[ "$target" == *:* ]]; then
            # shellcheck disable=SC2053 # NAME is a pattern: driving*:training.batch_size=2
            [[ "$name" == ${target%%:*} ]] && printf '%s\0' --set "${s#*:}"
        else
            printf '%s\0' --set "$s"
        fi
    done
}

# Updates OUT/<name>/reproduce.json: add-train SECONDS | eval SECONDS.
record() {
    python3 - "$out/$1/reproduce.json" "$2" "$3" <<'PY'
import json, os, sys, time
path, what, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
try:
    with open(path) as f:
        row = json.load(f)
except FileNotFoundError:
    row = {"train_seconds": 0.0}
if what == "add-train":
    row["train_seconds"] = row.get("train_seconds", 0.0) + seconds
else:
    row["eval_seconds"] = seconds
    row["date"] = time.strftime("%Y-%m-%d %H:%M")
tmp = path + ".tmp"
with open(tmp, "w") as f:
    json.dump(row, f, indent=2)
os.replace(tmp, path)
PY
}

# The optimiser steps of the newest checkpoint of a run folder, or nothing.
newest_step() {
    python3 - "$1/checkpoints" <<'PY'
import json, os, re, sys
best = None
try:
    names = os.listdir(sys.argv[1])
except FileNotFoundError:
    names = []
for name in names:
    m = re.fullmatch(r"epoch-(\d+)(?:-batch-(\d+))?", name)
    if m and os.path.exists(os.path.join(sys.argv[1], name, "state.json")):
        key = (int(m.group(1)), int(m.group(2) or 0))
        if best is None or key > best[0]:
            best = (key, name)
if best:
    with open(os.path.join(sys.argv[1], best[1], "state.json")) as f:
        print(json.load(f)["step"])
PY
}

now() { date +%s.%N; }
elapsed() { python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$1" "$2"; }

declare -A status=()
failed=0
for name in "${experiments[@]}"; do
    run="$out/$name"
    if [ -n "$only" ] && [[ ",$only," != *",$name,"* ]]; then
        [ -f "$run/test.json" ] || status[$name]="not run (not in --only)"
        continue
    fi
    if [ -f "$run/test.json" ]; then
        echo "== $name: finished earlier ($run/test.json), kept"
        continue
    fi
    key="${needs[$name]}"
    if [ -z "${data[$key]:-}" ]; then
        echo "notice: $name skipped: no --$key root" >&2
        status[$name]="skipped: no --$key root"
        continue
    fi
    mkdir -p "$run" || exit 2
    args=(--config "configs/$name.ron" --output "$run")
    eval_args=(--checkpoint "$run" --json "$run/test.json.part")
    case "$key" in
        s3dis) data_args=(--data-root "${data[$key]}" --set "dataset.cache=$(ron_string "$out/cache/s3dis")") ;;
        semantic-kitti) data_args=(--data-root "${data[$key]}" --set "dataset.cache=$(ron_string "$out/cache/semantic_kitti")") ;;
        kitti-tracking) data_args=(--set "dataset.kitti_tracking=$(ron_string "${data[$key]}")") ;;
        modelnet40) data_args=(--data-root "${data[$key]}") ;;
    esac
    args+=("${data_args[@]}")
    eval_args+=("${data_args[@]}")
    parent="${starts_from[$name]:-}"
    if [ -n "$parent" ]; then
        if [ -z "$(newest_step "$out/$parent")" ]; then
            echo "notice: $name skipped: it starts from the $parent run, which has no checkpoint in $out/$parent" >&2
            status[$name]="skipped: needs the $parent run"
            continue
        fi
        args+=(--set "model.init_from=$(ron_string "$out/$parent")")
    fi
    [ -z "$device" ] || { args+=(--device "$device"); eval_args+=(--device "$device"); }
    mapfile -d '' own < <(settings_for "$name" ${sets[@]+"${sets[@]}"})
    mapfile -d '' own_eval < <(settings_for "$name" ${eval_sets[@]+"${eval_sets[@]}"})
    args+=(${own[@]+"${own[@]}"})
    eval_args+=(${own[@]+"${own[@]}"} ${own_eval[@]+"${own_eval[@]}"})

    step="$(newest_step "$run")"
    train=yes
    if [ -n "$step" ]; then
        if [ -n "$max_steps" ] && [ "$step" -ge "$max_steps" ]; then
            echo "== $name: the run is at step $step of --max-steps $max_steps: evaluating it"
            train=no
        else
            echo "== $name: continuing the run in $run (step $step)"
            args+=(--resume)
        fi
    else
        echo "== $name: training"
    fi
    [ -z "$max_steps" ] || args+=(--steps "$max_steps")
    if [ "$train" = yes ]; then
        start="$(now)"
        echo "\$ pccn-train ${args[*]}" >>"$run/train.log"
        "$bin/pccn-train" "${args[@]}" 2>&1 | tee -a "$run/train.log"
        code="${PIPESTATUS[0]}"
        record "$name" add-train "$(elapsed "$start" "$(now)")"
        if [ "$code" != 0 ]; then
            echo "reproduce_paper.sh: $name: pccn-train failed (exit $code); see $run/train.log" >&2
            status[$name]="failed in training (exit $code): see $name/train.log"
            failed=1
            continue
        fi
    fi
    echo "== $name: evaluating"
    start="$(now)"
    echo "\$ pccn-eval ${eval_args[*]}" >>"$run/eval.log"
    "$bin/pccn-eval" "${eval_args[@]}" 2>&1 | tee -a "$run/eval.log"
    code="${PIPESTATUS[0]}"
    if [ "$code" != 0 ] || [ ! -f "$run/test.json.part" ]; then
        echo "reproduce_paper.sh: $name: pccn-eval failed (exit $code); see $run/eval.log" >&2
        status[$name]="failed in evaluation (exit $code): see $name/eval.log"
        failed=1
        continue
    fi
    record "$name" eval "$(elapsed "$start" "$(now)")"
    mv "$run/test.json.part" "$run/test.json"
done

# The tables, from what the run folders hold (rows of earlier runs included).
notes=()
for name in "${!status[@]}"; do notes+=("$name=${status[$name]}"); done
commit="$(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo unknown)"
[ -z "$(git -C "$repo" status --porcelain --untracked-files=no 2>/dev/null)" ] || commit="$commit (with uncommitted changes)"
cpu="$(sed -n 's/^model name\s*:\s*//p' /proc/cpuinfo 2>/dev/null | head -1)"
gpus="$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | paste -sd, - || true)"
python3 - "$out" "$commit" "${cpu:-unknown CPU} ($(nproc 2>/dev/null || echo '?') threads)${gpus:+; GPUs: $gpus}" "$max_steps" ${notes[@]+"${notes[@]}"} <<'PY'
import json, os, re, sys, time

out, commit, machine, max_steps = sys.argv[1:5]
notes = dict(arg.split("=", 1) for arg in sys.argv[5:])

def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (FileNotFoundError, json.JSONDecodeError):
        return None

def report(name, kind):
    scores = load(os.path.join(out, name, "test.json"))
    return scores, (scores or {}).get("report", {}).get(kind)

def pct(v):
    return "-" if v is None else f"{100 * v:.2f}"

def wall(seconds):
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"

def trained(name, scores):
    """How far the evaluated checkpoint trained, from its state and the run's experiment."""
    state = load(os.path.join(scores["checkpoint"], "state.json")) or {}
    try:
        with open(os.path.join(out, name, "experiment.ron")) as f:
            epochs = re.search(r"\bepochs:\s*(\d+)", f.read())
    except FileNotFoundError:
        epochs = None
    total = epochs.group(1) if epochs else "?"
    step, epoch, inside = state.get("step", "?"), state.get("epoch", "?"), state.get("batches_done", 0)
    steps = f"{step} step" + ("" if step == 1 else "s")
    if inside:
        return f"{steps}, inside epoch {epoch + 1}/{total}"
    return f"{steps}, {epoch}/{total} epochs"

def row_tail(name, scores):
    """device, date, wall time, trained: or the row's status."""
    if scores is None:
        return [notes.get(name, "not run"), "-", "-", "-"]
    row = load(os.path.join(out, name, "reproduce.json")) or {}
    seconds = row.get("train_seconds", 0.0) + row.get("eval_seconds", 0.0)
    train_device = None
    try:
        with open(os.path.join(out, name, "experiment.ron")) as f:
            found = re.search(r"^\s*device:\s*(\S+?),?\s*$", f.read(), re.M)
            train_device = found.group(1) if found else None
    except FileNotFoundError:
        pass
    device = scores.get("device", "?")
    if train_device and train_device != device:
        device = f"{train_device} (train), {device} (eval)"
    return [device, row.get("date", "-"), wall(seconds), trained(name, scores)]

def table(title, columns, rows, after=()):
    lines = [f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines + [""] + list(after) + [""])

tail = ["device", "date", "wall time (train + eval)", "trained"]
sections = []

# Table 1: S3DIS Area 5.
scores, seg = report("s3dis", "segmentation")
seg = seg or {}
sections.append(table(
    "Table 1: S3DIS, Area 5",
    ["method", "experiment", "mIoU", "paper mIoU", "mAcc", "paper mAcc"] + tail,
    [
        ["PCCN", "`s3dis`", pct(seg.get("miou_all_classes")), "58.27", pct(seg.get("macc")), "67.01"] + row_tail("s3dis", scores),
        ["PointNet", "not run here", "-", "41.09", "-", "-", "-", "-", "-", "-"],
    ],
    ["The paper quotes PointNet's 41.09 from PointNet's own paper; it is not an experiment of this repository.",
     "mIoU averages all 13 classes, an absent class counting 0 (`miou_all_classes`), as the paper's tables do."],
))

# Table 2: driving scenes.
rows = []
for method, name, paper_miou, paper_mb in [
    ("PCCN", "driving", "46.35", "9.34"),
    ("PointNet", "driving_pointnet", "-", "20.34"),
    ("3D-FCN", "driving_fcn", "-", "74.66"),
    ("3D-FCN + PCCN", "driving_fcn_pccn", "58.06", "74.66 + 0.01"),
]:
    scores, every = report(name, "segmentation")
    every = every or {}
    # The paper's protocol (scans sampled from each test snippet) where the experiment sets it.
    paper_way = (every.get("protocol") or {}).get("report") or every
    mb = "-" if scores is None else f"{scores['megabytes']:.2f}"
    rows.append([method, f"`{name}`", pct(paper_way.get("point_acc")), "-", pct(paper_way.get("miou_all_classes")), paper_miou,
                 pct(every.get("miou_all_classes")), mb, paper_mb] + row_tail(name, scores))
sections.append(table(
    "Table 2: driving scenes (SemanticKITTI standing in for the paper's data)",
    ["method", "experiment", "pointAcc", "paper pointAcc", "mIoU", "paper mIoU", "mIoU, every test scan", "model MB", "paper MB"] + tail,
    rows,
    ["pointAcc and mIoU: the paper's protocol (10 scans sampled from each test snippet, `test_frames_per_sequence`) where the "
     "experiment sets it, else every test scan; \"every test scan\" scores them all.",
     "Model MB: parameters x 4 bytes / 10^6, as pccn-eval reports it. The paper gives 3D-FCN + PCCN as \"just 0.01 MB\" larger than the 3D-FCN.",
     "A \"-\" under paper: the number is not in this repository's documents of the paper."],
))

# Table 3: lidar flow.
rows = []
for method, name, paper in [("3D-FCN", "lidar_flow_fcn", ["-", "-", "-"]), ("3D-FCN + PCCN", "lidar_flow", ["7.81", "19.84", "5.97"])]:
    scores, flow = report(name, "flow")
    predicted = (flow or {}).get("predicted") or {}
    epe = predicted.get("epe")
    rows.append([method, f"`{name}`", "-" if epe is None else f"{100 * epe:.2f}", paper[0],
                 pct(predicted.get("outliers_10cm")), paper[1], pct(predicted.get("outliers_20cm")), paper[2]] + row_tail(name, scores))
sections.append(table(
    "Table 3: lidar flow (KITTI tracking standing in for the paper's data)",
    ["method", "experiment", "EPE (cm)", "paper EPE", "outliers > 10 cm (%)", "paper", "outliers > 20 cm (%)", "paper"] + tail,
    rows,
))

# ModelNet40.
scores, cls = report("modelnet40", "classification")
acc = (cls or {}).get("accuracy")
sections.append(table(
    "ModelNet40 classification",
    ["method", "experiment", "accuracy (%)", "paper accuracy (%)"] + tail,
    [["PCCN", "`modelnet40`", pct(acc), "88.9"] + row_tail("modelnet40", scores)],
))

head = [
    "# The paper's tables, reproduced",
    "",
    f"Written {time.strftime('%Y-%m-%d %H:%M')} by scripts/reproduce_paper.sh (commit {commit}) on {machine}.",
    "Each row is one experiment (`configs/<experiment>.ron`), trained and scored on its test split; its run folder is beside this file.",
]
if max_steps:
    head.append(f"Trained with --max-steps {max_steps}: the rows show that the pipeline runs, not the paper's results.")
text = "\n".join(head) + "\n\n" + "\n".join(sections)
tmp = os.path.join(out, "tables.md.tmp")
with open(tmp, "w") as f:
    f.write(text)
os.replace(tmp, os.path.join(out, "tables.md"))
print(f"tables written to {os.path.join(out, 'tables.md')}")
PY
exit "$failed"

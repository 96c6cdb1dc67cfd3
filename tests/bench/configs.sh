# Sourced by the bench scripts (bench_configs, start_system, cli, field). bench_configs DIR INSTANCE [FIFO_PRIORITY] writes DIR/exoteach.toml
# and DIR/plant.toml from the shipped files, on the realtime clock, with the instance, data folder
# and iceoryx2 root path (DIR/iox2) of the bench's own. FIFO_PRIORITY 0 (the default) runs the loop
# with SCHED_OTHER and no mlockall; anything else as shipped, at that priority.
bench_configs() {
  local dir=$1 instance=$2 fifo=${3:-}
  local common=(-e "s|^instance = .*|instance = \"$instance\"|"
                -e "s|^clock = .*|clock = \"realtime\"|"
                -e "s|^\[ipc\]|[ipc]\nroot_path = \"$dir/iox2\"|")
  local sched=()
  if [ -n "$fifo" ]; then
    sched=(-e "s|^fifo_priority = [0-9]*|fifo_priority = $fifo|"
           -e "s|^mlockall = .*|mlockall = $([ "$fifo" -gt 0 ] && echo true || echo false)|")
  fi
  sed "${common[@]}" "${sched[@]}" \
      -e "s|^data = .*|data = \"$dir/data\"|" \
      -e "s|^robot = .*|robot = \"$top/config/robots/exo4.urdf\"|" \
      "$top/config/exoteach.toml" > "$dir/exoteach.toml"
  sed "${common[@]}" -e "s|^urdf = .*|urdf = \"$top/config/robots/exo4.urdf\"|" \
      "$top/config/plant.toml" > "$dir/plant.toml"
}

# cli ARGS...: the command line on the bench's daemon; field NAME: one field of a JSON object on stdin.
cli() { "$bin/exoteach" "$@" --config "$dir/exoteach.toml"; }
field() { python3 -c "import json,sys; s=json.load(sys.stdin); print(s[sys.argv[1]])" "$1"; }

# start_system: with $bin, $dir and $instance set, starts exoteachd on DIR's configuration, then
# (once it answers) the plant, and returns when the daemon says it is ready; $daemon and $plant are
# their pids. On exit both are stopped, DIR is removed and so is the instance's shared memory.
start_system() {
  "$bin/exoteachd" --config "$dir/exoteach.toml" 2> "$dir/daemon.log" &
  daemon=$!
  plant=$daemon
  trap stop_system EXIT
  # The plant only once the daemon answers: a plant stepping without commands lets the arm fall.
  for _ in $(seq 200); do
    cli status --timeout-ms 100 > /dev/null 2>&1 && break
    sleep 0.05
  done
  "$bin/exoteach-plant" run --config "$dir/plant.toml" 2> "$dir/plant.log" &
  plant=$!
  for _ in $(seq 200); do
    [ "$(cli status --json --timeout-ms 100 2> /dev/null | field ready 2> /dev/null)" = "True" ] && break
    sleep 0.05
  done
}

stop_system() {
  kill -TERM "$plant" "$daemon" 2> /dev/null || true
  wait "$plant" "$daemon" 2> /dev/null || true
  rm -rf "$dir"
  # iceoryx2 keeps one management segment per instance after its last node is gone.
  rm -f "/dev/shm/$instance".*
}

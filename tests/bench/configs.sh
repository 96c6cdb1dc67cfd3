# Sourced by the bench scripts: bench_configs DIR INSTANCE [FIFO_PRIORITY] writes DIR/exoteach.toml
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

#!/usr/bin/env bash
# Screenshots of the GUI's three views from a real window under Xvfb (the
# README's pictures): docs/images/gui-{synthesis,align,maps}.png.
# Needs xvfb, xauth, imagemagick, mesa (see .ci/run); run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p movemap-gui
export XDG_RUNTIME_DIR
XDG_RUNTIME_DIR=$(mktemp -d)
chmod 700 "$XDG_RUNTIME_DIR"
export MOVEMAP_CONFIG_DIR="$XDG_RUNTIME_DIR/config"
shoot() { # view, extra options…
  local view=$1; shift
  xvfb-run -a -s "-screen 0 1400x860x24" bash -c "
    target/release/movemap-gui --view $view $* assets/demo.movemap.json &
    pid=\$!
    sleep \${GUI_WAIT_S:-12}
    import -window root docs/images/gui-$view.png
    kill \$pid"
  echo "wrote docs/images/gui-$view.png"
}
shoot synthesis --emotion happiness
shoot align
shoot maps

# t04: trees can be reused as subtrees. `{speed}` inside `spin` is a port: each use
# binds it to a blackboard key of the caller or to a value. `blackboard:` gives initial
# values, and `trrg-run ... --set fast=4.0` overrides one from the command line.
version: 1
main: twice
scene: empty
imports: [lib/spins.yaml]
blackboard:
  fast: 3.0
trees:
  twice:
    sequence:
      children:
        - subtree: {id: spin, name: slow_spin, ports: {speed: 1.0}}
        - subtree: {id: spin, name: fast_spin, ports: {speed: "{fast}"}}

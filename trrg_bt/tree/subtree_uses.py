"""Which trees of a document use which as subtrees, as a graph of tree ids: the trees on
its cycles (a tree that, through its subtrees, uses itself can never be built), the
shortest such cycle to show, and a tree's size with its subtrees expanded, which can grow
as the power of the nesting. The walks over the graph are iterative (a chain of thousands
of trees must not exhaust Python's stack); a size is measured down one tree's own nodes,
whose nesting the loader has bounded."""

from __future__ import annotations

from collections import deque
from typing import Any


def trees_on_cycles(uses: dict[str, list[str]]) -> dict[str, set[str]]:
    """Each tree id on a cycle of subtree uses, with the ids of its strongly connected
    component (Tarjan's algorithm, on an explicit stack: a chain of thousands of trees
    must not exhaust Python's)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    on_cycles: dict[str, set[str]] = {}
    for start in uses:
        if start in index:
            continue
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        work = [(start, iter(uses[start]))]
        while work:
            tree_id, used = work[-1]
            for other in used:
                if other not in index:
                    index[other] = low[other] = len(index)
                    stack.append(other)
                    on_stack.add(other)
                    work.append((other, iter(uses[other])))
                    break
                if other in on_stack:
                    low[tree_id] = min(low[tree_id], index[other])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[tree_id])
                if low[tree_id] == index[tree_id]:
                    component: set[str] = set()
                    member = None
                    while member != tree_id:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                    if len(component) > 1 or tree_id in uses[tree_id]:
                        on_cycles.update(dict.fromkeys(component, component))
    return on_cycles


def shortest_cycle(uses: dict[str, list[str]], start: str, component: set[str]) -> list[str]:
    """The shortest chain of subtree uses from `start` back to itself, inside its component."""
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        tree_id = queue.popleft()
        for other in uses[tree_id]:
            if other == start:
                chain = [tree_id]
                while chain[-1] != start:
                    chain.append(came_from[chain[-1]])
                return [*reversed(chain), start]
            if other in component and other not in came_from:
                came_from[other] = tree_id
                queue.append(other)
    return [start, start]  # not reached: every member of a component is on a cycle


def used_first(uses: dict[str, list[str]], main: str) -> list[str]:
    """The tree ids `main` reaches through subtrees (itself last), each after those it uses."""
    order: list[str] = []
    seen = {main}
    work = [(main, iter(uses[main]))]
    while work:
        tree_id, used = work[-1]
        for other in used:
            if other not in seen:
                seen.add(other)
                work.append((other, iter(uses[other])))
                break
        else:
            work.pop()
            order.append(tree_id)
    return order


def expanded_size(node: Any, measured: dict[str, tuple[int, int]], cap: int) -> tuple[int, int]:
    """(nodes, levels) of a tree's node with its subtrees expanded, `measured` holding the
    trees it uses; the count stops growing at `cap`. A subtree use builds no node of its
    own but is a level of the builder's recursion."""
    if node.kind == "subtree":
        nodes, depth = measured.get(node.subtree_id or "", (0, 0))
        return nodes, depth + 1
    nodes, depth = 1, 0
    for child in node.children:
        child_nodes, child_depth = expanded_size(child, measured, cap)
        nodes = min(nodes + child_nodes, cap)
        depth = max(depth, child_depth)
    return nodes, depth + 1

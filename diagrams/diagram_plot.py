"""A picture of a Diagram's wiring without Graphviz: layered boxes and arrows with matplotlib.

``eddy-drake diagram`` renders ``GetGraphvizString`` with Graphviz's ``dot`` when it is installed;
this is the fallback, so the command always produces an image.  Layers: the longest path from the
systems without inputs, after dropping the edges that close feedback loops (found by depth-first
search), so the control loop reads left to right with its feedback arrows drawn back.
"""

from __future__ import annotations

from collections import defaultdict


def diagram_edges(diagram):
    """[(source system name, output port name, sink system name, input port name)]."""
    edges = []
    for (sink, input_index), (source, output_index) in diagram.connection_map().items():
        edges.append(
            (
                source.get_name(),
                source.get_output_port(int(output_index)).get_name(),
                sink.get_name(),
                sink.get_input_port(int(input_index)).get_name(),
            )
        )
    return sorted(edges)


def layers(names, edges):
    """Layer index per system: longest path over the graph with its back edges removed."""
    successors = defaultdict(list)
    for source, _, sink, _ in edges:
        successors[source].append(sink)
    state, back = {}, set()

    def visit(node):  # iterative DFS would be longer; diagrams here are small
        state[node] = "open"
        for nxt in successors[node]:
            if state.get(nxt) == "open":
                back.add((node, nxt))
            elif nxt not in state:
                visit(nxt)
        state[node] = "done"

    for name in names:
        if name not in state:
            visit(name)
    forward = [(s, t) for s, _, t, _ in edges if (s, t) not in back]
    layer = dict.fromkeys(names, 0)
    for _ in names:  # Bellman-Ford style relaxation of the longest path on a DAG
        for s, t in forward:
            layer[t] = max(layer[t], layer[s] + 1)
    return layer, back


def plot_diagram(diagram, path) -> None:
    """Writes a PNG (or any matplotlib format, by suffix) of ``diagram``'s subsystems and wiring."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [system.get_name() for system in diagram.GetSystems()]
    edges = diagram_edges(diagram)
    layer, back = layers(names, edges)
    columns = defaultdict(list)
    for name in names:
        columns[layer[name]].append(name)
    position = {}
    for column, members in columns.items():
        for row, name in enumerate(sorted(members)):
            position[name] = (column * 3.2, -row * 1.3 - 0.6 * (column % 2))
    width = 3.2 * (max(columns) + 1)
    height = 1.3 * max(len(m) for m in columns.values()) + 1.5
    fig, ax = plt.subplots(figsize=(max(8, width * 1.1), max(4, height * 0.9)))
    for name, (x, y) in position.items():
        ax.text(
            x, y, name, ha="center", va="center", fontsize=8,
            bbox=dict(boxstyle="round,pad=0.4", fc="#e8f0fe", ec="#3b6fb6"),
        )  # fmt: skip
    for source, output, sink, _ in edges:
        (x0, y0), (x1, y1) = position[source], position[sink]
        feedback = (source, sink) in back
        ax.annotate(
            "",
            xy=(x1 - 0.9, y1),
            xytext=(x0 + 0.9, y0),
            arrowprops=dict(
                arrowstyle="->",
                color="#c0392b" if feedback else "0.35",
                lw=0.8,
                connectionstyle="arc3,rad=0.35" if feedback else "arc3,rad=0.05",
            ),
        )
        ax.text((x0 + x1) / 2, (y0 + y1) / 2 + 0.12, output, fontsize=5.5, color="0.3", ha="center")
    xs = [x for x, _ in position.values()]
    ys = [y for _, y in position.values()]
    ax.set_xlim(min(xs) - 1.6, max(xs) + 1.6)
    ax.set_ylim(min(ys) - 1.0, max(ys) + 1.0)
    ax.set_title(f"{diagram.get_name()}  (red: feedback connections)")
    ax.axis("off")
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)

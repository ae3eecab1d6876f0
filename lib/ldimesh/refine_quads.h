// Quad 2-refinement (thesis Sec. 5.2.2 (i), Fig. 5.8(d)-(e), after Ebeida et al. 2011): every
// cell has two "edge nodes" at diagonally opposite corners, and every edge exactly one edge-node
// end. The initial edge nodes are the vertices at pixel (x, y) with x + y even (a chessboard).
// The edge nodes of the cells marked for subdivision become active; every cell with an active
// corner is split: with both edge nodes active into four quads, with one into three (the corner
// template: the two edges at the active node are halved, a centre vertex joins their midpoints
// and the opposite corner). The edges at an active node are halved in every cell around it, so no
// vertex hangs. Afterwards the active nodes stop being edge nodes and the new edge midpoints
// start: the invariants hold again for the children.
#pragma once
#include <vector>

#include "ldimesh/refine_cells.h"

namespace hpv::ldi::refine {

// Chessboard edge nodes of the vertices (cm.vert's lattice coordinates; `scale` per pixel).
std::vector<char> chessboard_edge_nodes(const CellMesh& cm, long scale);

// Active[v]: v is an edge node of a marked leaf.
std::vector<char> active_nodes(const CellMesh& cm, const std::vector<char>& edge_node, const std::vector<char>& marked);

// The leaves with an active corner (their centres and the midpoints of the edges at their active
// corners are needed), and those edges as (a, b) pairs in leaf order, each once.
struct Transition {
  std::vector<std::size_t> leaves;
  std::vector<std::pair<int, int>> edges;
};
Transition transition_cells(const CellMesh& cm, const std::vector<char>& active);

// Splits the transition leaves (their centres and midpoints must exist) and moves the edge-node
// flags: active nodes lose them, the new edge midpoints get them.
void split_transitions(CellMesh& cm, const std::vector<char>& active, std::vector<char>& edge_node);

}  // namespace hpv::ldi::refine

#version 450
// One correction sub-pass of the appearance-space synthesis (Lefebvre & Hoppe 2006): every texel of
// the sub-pass (offset_x + 2i, offset_y + 2j of the coordinate grid) takes, of its candidates, the
// exemplar coordinate whose neighbourhood best matches the one synthesized around it, reading the
// grid as the sub-pass found it (a copy: where the grid's size is odd, its wrap makes neighbours of
// the same sub-pass), so that invocations never race. The contract (candidates and their
// order, addressing, keeping coordinates inside, integer distances) is compute/kernels/
// texture_correction.h's; its CPU twin correct_on_cpu gives the same coordinates bit for bit, which
// the tests check.
//
// One invocation per texel of the sub-pass's range [first_item, end_item) (row-major over the
// sub-pass; a large level is corrected in several dispatches); the dispatch's y spreads large counts
// (item = first_item + (group.y x groups_per_row + group.x) x 64 + local).

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Before { ivec2 before[]; };      // the grid, row-major, as found
layout(std430, set = 0, binding = 1) writeonly buffer Coords { ivec2 coords[]; };     // the grid, written
layout(std430, set = 0, binding = 2) readonly buffer Appearance { int appearance[]; };  // texel x 8 + d
layout(std430, set = 0, binding = 3) readonly buffer Similar { ivec2 similar[]; };      // texel x 2 + k: its (x, y)

layout(push_constant) uniform Params {
    int grid_width, grid_height;
    int exemplar_width, exemplar_height;
    int periodic, spacing;
    int offset_x, offset_y;
    uint sub_width;
    uint first_item, end_item;
    uint groups_per_row;
} p;

const int DIMS = 8;
const int COHERENCE = 2;
const ivec2 NEIGHBOURS[8] = ivec2[8](ivec2(-1, -1), ivec2(0, -1), ivec2(1, -1), ivec2(-1, 0), ivec2(1, 0), ivec2(-1, 1),
                                     ivec2(0, 1), ivec2(1, 1));

// c modulo n in [0, n): GLSL leaves % undefined for negative operands. (A float quotient, to spare
// CPU devices' lane-by-lane integer division, measured no faster on lavapipe.)
int wrap(int c, int n) { return c >= 0 ? c % n : n - 1 - (-c - 1) % n; }
ivec2 wrap(ivec2 c, ivec2 n) { return ivec2(wrap(c.x, n.x), wrap(c.y, n.y)); }

// Exemplar texel c's index: wrapped where the exemplar tiles, clamped where it does not.
int texel_index(ivec2 c) {
    ivec2 size = ivec2(p.exemplar_width, p.exemplar_height);
    c = p.periodic != 0 ? wrap(c, size) : clamp(c, ivec2(0), size - 1);
    return c.y * size.x + c.x;
}

// Inside the exemplar: wrapped, or (non-periodic) with its neighbourhood at the spacing inside it.
ivec2 keep_inside(ivec2 c) {
    ivec2 size = ivec2(p.exemplar_width, p.exemplar_height);
    if (p.periodic != 0) return wrap(c, size);
    ivec2 margin = min(ivec2(p.spacing), (size - 1) / 2);
    return clamp(c, margin, size - 1 - margin);
}

ivec2 grid_coord(ivec2 at) {
    ivec2 size = ivec2(p.grid_width, p.grid_height);
    at += mix(ivec2(0), size, lessThan(at, ivec2(0)));  // at is within one texel of the grid
    at -= mix(ivec2(0), size, greaterThanEqual(at, size));
    return before[at.y * size.x + at.x];
}

int wanted[8 * DIMS];

uint distance_to(ivec2 c) {
    uint sum = 0u;
    for (int n = 0; n < 8; ++n) {
        int base = texel_index(c + p.spacing * NEIGHBOURS[n]) * DIMS;
        for (int d = 0; d < DIMS; ++d) {
            int diff = appearance[base + d] - wanted[n * DIMS + d];
            sum += uint(diff * diff);
        }
    }
    return sum;
}

void main() {
    uint item = p.first_item + (gl_WorkGroupID.y * p.groups_per_row + gl_WorkGroupID.x) * 64u + gl_LocalInvocationID.x;
    if (item >= p.end_item) return;
    ivec2 at = ivec2(p.offset_x + 2 * int(item % p.sub_width), p.offset_y + 2 * int(item / p.sub_width));

    for (int n = 0; n < 8; ++n) {
        int base = texel_index(grid_coord(at + NEIGHBOURS[n])) * DIMS;
        for (int d = 0; d < DIMS; ++d) wanted[n * DIMS + d] = appearance[base + d];
    }
    ivec2 best_coord = grid_coord(at);
    uint best = distance_to(best_coord);
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 offset = ivec2(dx, dy);
            ivec2 implied = keep_inside(grid_coord(at + offset) - p.spacing * offset);
            if (dx != 0 || dy != 0) {
                uint d = distance_to(implied);
                if (d < best) { best = d; best_coord = implied; }
            }
            for (int k = 0; k < COHERENCE; ++k) {
                ivec2 candidate = keep_inside(similar[texel_index(implied) * COHERENCE + k]);
                uint d = distance_to(candidate);
                if (d < best) { best = d; best_coord = candidate; }
            }
        }
    coords[at.y * p.grid_width + at.x] = best_coord;
}

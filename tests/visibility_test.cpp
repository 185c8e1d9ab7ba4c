// What the .glb leaves out (src/visibility.cpp): a strand under an opaque stack is culled, a strand on
// top never is, nor one beside the stack; a straight strand keeps its ends, a crooked one every vertex;
// the mask never depends on the threads; an opaque bottom run of layers is one textured quad (planGlb).
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>

namespace felt {
namespace {

// Hand-made flat felt: strands given in output pixels (x right, y down) of a W x H piece at 1 mm a
// pixel, each a straight line of `segments` segments in its layer (layers bottom to top, z = layer).
struct Line { int layer; glm::vec2 a, b; int segments = 10; };
struct Piece { FiberSet fibers; LitFibers lit; };

Piece handMade(int W, int H, int layers, const std::vector<float>& opacity, const std::vector<Line>& lines) {
    Piece p;
    FiberSet& f = p.fibers;
    f.pitch = 0.001f;
    f.normal = {glm::vec3(0, 0, 1)};
    f.layerOpacity = opacity;
    p.lit.layerOpacity = opacity;
    for (int L = 0; L < layers; ++L) {
        f.layerStart.push_back(uint32_t(f.fiberStart.size()));
        f.layerKind.push_back(StrandKind::Undirected);
        for (const Line& l : lines) {
            if (l.layer != L) continue;
            f.fiberStart.push_back(uint32_t(f.positions.size()));
            f.color.push_back(glm::vec3(0.5f));
            f.root.push_back(0);
            for (int i = 0; i <= l.segments; ++i) {
                const glm::vec2 q = l.a + (l.b - l.a) * (float(i) / float(l.segments));
                f.positions.push_back({(q.x - 0.5f * W) * f.pitch, (0.5f * H - q.y) * f.pitch, float(L) * f.pitch});
                p.lit.color.push_back(glm::vec3(0.5f));
            }
        }
    }
    f.layerStart.push_back(uint32_t(f.fiberStart.size()));
    f.fiberStart.push_back(uint32_t(f.positions.size()));
    positionBounds(f, f.boundsMin, f.boundsMax);
    return p;
}

// Whether any segment of fiber fi is seen.
bool anySeen(const FiberSet& f, const BigArray<uint8_t>& seen, size_t fi) {
    if (seen.empty()) return true;
    for (uint32_t v = f.fiberStart[fi]; v + 1 < f.fiberStart[fi + 1]; ++v)
        if (seen[v]) return true;
    return false;
}

// Layers 1..8: opaque strands every half pixel over rows 10..50 of columns 10..50 (each layer alone
// leaves T about 0 there: tents 0.5 px apart); layer 0: a probe under the middle and one beside the
// stack; layer 9: a probe on top, opacity 0.1.
Piece stack() {
    std::vector<Line> lines;
    for (int L = 1; L <= 8; ++L)
        for (float y = 10.0f; y <= 50.0f; y += 0.5f) lines.push_back({L, {10.0f, y}, {50.0f, y}, 40});
    lines.push_back({0, {25.0f, 30.5f}, {35.0f, 30.5f}});  // fiber 0: under the stack
    lines.push_back({0, {60.0f, 30.0f}, {70.0f, 30.0f}});  // fiber 1: beside it
    lines.push_back({9, {25.0f, 30.0f}, {35.0f, 30.0f}});  // the last fiber: on top
    std::vector<float> opacity(10, 1.0f);
    opacity[9] = 0.1f;
    return handMade(80, 60, 10, opacity, lines);
}

TEST(Visibility, StrandUnderAnOpaqueStackIsCulledOneOnTopNever) {
    const Piece p = stack();
    const FiberSet& f = p.fibers;
    const BigArray<uint8_t> seen = cullHidden(f, p.lit);
    ASSERT_EQ(seen.size(), f.vertexCount());
    EXPECT_FALSE(anySeen(f, seen, 0)) << "a strand under eight opaque layers is written";
    EXPECT_TRUE(anySeen(f, seen, 1)) << "a strand beside the stack is culled";
    const size_t top = f.fiberCount() - 1;
    for (uint32_t v = f.fiberStart[top]; v + 1 < f.fiberStart[top + 1]; ++v) EXPECT_TRUE(seen[v]) << "top strand segment " << v;
    // The stack's top layer is seen (nothing but the translucent probe lies over it) ...
    for (uint32_t fi = f.layerStart[8]; fi < f.layerStart[9]; ++fi) EXPECT_TRUE(anySeen(f, seen, fi)) << "top opaque layer, fiber " << fi;
    // ... and the bottom one's middle is not (its ends, at the stack's edge, are).
    size_t hidden = 0, middle = 0;
    for (uint32_t fi = f.layerStart[1]; fi < f.layerStart[2]; ++fi)
        for (uint32_t v = f.fiberStart[fi]; v + 1 < f.fiberStart[fi + 1]; ++v) {
            const glm::vec2 q(f.positions[v].x / f.pitch + 40.0f, 30.0f - f.positions[v].y / f.pitch);
            if (q.x < 20.0f || q.x > 40.0f || q.y < 20.0f || q.y > 40.0f) continue;
            ++middle;
            hidden += !seen[v];
        }
    EXPECT_GT(middle, 0u);
    EXPECT_EQ(hidden, middle) << "segments of the bottom opaque layer under seven more";
    // Its edge is seen: nothing covers past the stack.
    EXPECT_TRUE(seen[f.fiberStart[f.layerStart[1]]]);
}

TEST(Visibility, TranslucentLayersHideNothing) {
    // The paper's opacity 0.1: twelve layers leave T = 0.9^11 = 0.31 over the bottom one, far above 1/255.
    Piece p = stack();
    for (float& a : p.lit.layerOpacity) a = 0.1f;
    p.fibers.layerOpacity = p.lit.layerOpacity;
    const BigArray<uint8_t> seen = cullHidden(p.fibers, p.lit);
    for (size_t fi = 0; fi < p.fibers.fiberCount(); ++fi) EXPECT_TRUE(anySeen(p.fibers, seen, fi)) << "fiber " << fi;
}

TEST(Visibility, MarginHoldsAnObliqueView) {
    // A probe under the stack's edge, 1.2 px inside it: hidden from the front with no margin; with the
    // margin of 2 px its tent could show past the edge, so it is kept.
    Piece p = stack();
    FiberSet& f = p.fibers;
    for (uint32_t v = f.fiberStart[0]; v < f.fiberStart[1]; ++v) f.positions[v].y = (0.5f * 60 - 11.2f) * f.pitch;
    positionBounds(f, f.boundsMin, f.boundsMax);
    EXPECT_FALSE(anySeen(f, cullHidden(f, p.lit, 0.0f), 0));
    EXPECT_TRUE(anySeen(f, cullHidden(f, p.lit, 2.0f), 0));
}

TEST(Visibility, SameMaskAtAnyThreadCount) {
    const Image img = test::photoLike(24, 20);
    Settings s = test::smallSettings();
    s.fibers.denseLayers = 6;
    s.fibers.denseOpacity = 1.0f;
    const test::Felt felt = test::feltOf(img, s, 7);
    setThreadCount(1);
    const BigArray<uint8_t> one = cullHidden(felt.fibers, felt.lit);
    const GlbSelection a = simplifyStrands(felt.fibers, felt.lit, one, 0.5f);
    setThreadCount(2);
    const BigArray<uint8_t> two = cullHidden(felt.fibers, felt.lit);
    const GlbSelection b = simplifyStrands(felt.fibers, felt.lit, two, 0.5f);
    setThreadCount(0);
    EXPECT_TRUE(one == two);
    EXPECT_TRUE(a.flags == b.flags);
    size_t culled = 0;
    for (uint8_t x : one) culled += !x;
    EXPECT_GT(culled, felt.fibers.vertexCount() / 10) << "six opaque layers hide little";
}

TEST(Visibility, StraightStrandKeepsItsEndsCrookedOneEveryVertex) {
    std::vector<Line> lines = {{0, {5.0f, 5.0f}, {15.0f, 5.0f}}, {0, {5.0f, 20.0f}, {15.0f, 20.0f}}};
    Piece p = handMade(30, 30, 1, {0.5f}, lines);
    FiberSet& f = p.fibers;
    // The second strand zigzags by 1 output pixel.
    for (uint32_t v = f.fiberStart[1]; v < f.fiberStart[2]; ++v) f.positions[v].y += ((v - f.fiberStart[1]) % 2 ? 1.0f : 0.0f) * f.pitch;
    const GlbSelection sel = simplifyStrands(f, p.lit, {}, 0.25f);
    ASSERT_FALSE(sel.all());
    EXPECT_EQ(sel.fiberVertices[0], 2u);
    EXPECT_EQ(sel.fiberVertices[1], 11u);
    EXPECT_EQ(sel.flags[f.fiberStart[0]], GlbSelection::kWritten | GlbSelection::kJoined);
    EXPECT_EQ(sel.flags[f.fiberStart[1] - 1], GlbSelection::kWritten);
    // A colour change along the straight strand keeps the vertex where it turns.
    p.lit.color[5] = glm::vec3(0.9f);
    EXPECT_GT(simplifyStrands(f, p.lit, {}, 0.25f).fiberVertices[0], 2u);
    // Nothing to leave out: every vertex, as writeGlb writes them without a selection.
    EXPECT_TRUE(simplifyStrands(f, p.lit, {}, 0.0f).all());
}

// The frame of a handMade piece: its W x H output raster, pixel (x, y) over the piece's (x, y).
Framing frameOf(const FiberSet& f, int W, int H) {
    Framing fr;
    fr.width = W;
    fr.height = H;
    fr.lo = {-0.5f * W * f.pitch, -0.5f * H * f.pitch, f.boundsMin.z};
    fr.hi = {0.5f * W * f.pitch, 0.5f * H * f.pitch, f.boundsMax.z};
    return fr;
}

TEST(Visibility, OpaqueBaseIsOneTexturedQuadUnderTheStrands) {
    // Layers 0, 1 opaque, layer 2 translucent: the base is layers 0 and 1, drawn into the texture (a
    // later strand over an earlier one where they cross), and only layer 2 is left as strands.
    std::vector<Line> lines = {{0, {2.0f, 10.3f}, {30.0f, 10.3f}, 28}, {1, {20.0f, 2.0f}, {20.0f, 18.0f}, 16},
                               {2, {4.0f, 15.0f}, {28.0f, 15.0f}, 24}};
    Piece p = handMade(32, 20, 3, {1.0f, 1.0f, 0.1f}, lines);
    const FiberSet& f = p.fibers;
    for (uint32_t v = f.fiberStart[1]; v < f.fiberStart[2]; ++v) p.lit.color[v] = glm::vec3(0.2f, 0.4f, 0.6f);
    ExportSettings s;
    s.compress = Compression::None;  // positions as given (Draco's grid would move them a little)
    const Framing fr = frameOf(f, 32, 20);
    const GlbPlan plan = planGlb(f, p.lit, fr, s);
    EXPECT_EQ(plan.baseLayers, 2u);
    ASSERT_EQ(plan.base.positions.size(), 4u);
    ASSERT_EQ(plan.base.textures.size(), 1u);
    ASSERT_EQ(plan.base.materials.size(), 1u);
    EXPECT_TRUE(plan.base.materials[0].mask);
    const Image& t = plan.base.textures[0].image;
    ASSERT_EQ(t.width, 32);
    ASSERT_EQ(t.height, 20);
    // Layer 0 runs along row 10 (y = 10.3), layer 1 down column 20, over it where they cross.
    EXPECT_EQ(t.at(5, 10), glm::vec4(glm::vec3(128.0f / 255.0f), 1.0f));  // 0.5 as COLOR_0 holds it
    EXPECT_EQ(t.at(20, 10).b, 153.0f / 255.0f);
    EXPECT_EQ(t.at(20, 4).b, 153.0f / 255.0f);
    EXPECT_EQ(t.at(5, 11).a, 0.0f) << "no strand there: open";
    EXPECT_EQ(t.at(5, 9).a, 0.0f);
    EXPECT_EQ(t.at(5, 15).a, 0.0f) << "the translucent layer is not in the base";
    // The base layers' strands are not written, the translucent one is.
    ASSERT_FALSE(plan.sel.all());
    EXPECT_EQ(plan.sel.fiberVertices[0], 0u);
    EXPECT_EQ(plan.sel.fiberVertices[1], 0u);
    EXPECT_GE(plan.sel.fiberVertices[2], 2u);
    // The quad spans the frame at the bottom of the felt, UV (0, 0) at its top-left.
    EXPECT_EQ(plan.base.positions[0], glm::vec3(fr.lo.x, fr.hi.y, f.boundsMin.z));
    EXPECT_EQ(plan.base.uvs[0], glm::vec2(0.0f, 0.0f));
    EXPECT_EQ(plan.base.positions[2], glm::vec3(fr.hi.x, fr.lo.y, f.boundsMin.z));
    EXPECT_EQ(plan.base.uvs[2], glm::vec2(1.0f, 1.0f));
}

TEST(Visibility, NoBaseWithoutAnOpaqueBottomOrWhenStrandsAreAskedFor) {
    std::vector<Line> lines = {{0, {2.0f, 10.3f}, {30.0f, 10.3f}, 28}, {1, {4.0f, 15.0f}, {28.0f, 15.0f}, 24}};
    const Piece paper = handMade(32, 20, 2, {0.1f, 0.1f}, lines);  // the paper's style: nothing opaque
    ExportSettings s;
    EXPECT_TRUE(planGlb(paper.fibers, paper.lit, frameOf(paper.fibers, 32, 20), s).base.positions.empty());
    const Piece picture = handMade(32, 20, 2, {1.0f, 0.1f}, lines);
    const Framing fr = frameOf(picture.fibers, 32, 20);
    EXPECT_EQ(planGlb(picture.fibers, picture.lit, fr, s).baseLayers, 1u);
    s.strandBase = true;
    EXPECT_TRUE(planGlb(picture.fibers, picture.lit, fr, s).base.positions.empty());
    s.strandBase = false;
    s.keepHidden = true;
    const GlbPlan all = planGlb(picture.fibers, picture.lit, fr, s);
    EXPECT_TRUE(all.base.positions.empty());
    EXPECT_TRUE(all.sel.all()) << "--keep-hidden --simplify 0: every strand, every vertex";
    // A piece whose every layer is opaque keeps its top layer as strands.
    const Piece solid = handMade(32, 20, 2, {1.0f, 1.0f}, lines);
    s.keepHidden = false;
    EXPECT_EQ(planGlb(solid.fibers, solid.lit, frameOf(solid.fibers, 32, 20), s).baseLayers, 1u);
}

TEST(Visibility, TranslucentStrandTakesAWiderTolerance) {
    // The same strand, zigzagging by 0.4 output pixels, in an opaque layer and in one of opacity 0.1: at
    // --simplify 0.25 the opaque one keeps every vertex, the translucent one (tolerance 0.25 / 0.1, at most
    // kMaxTranslucentScale x 0.25) its ends.
    std::vector<Line> lines = {{0, {5.0f, 5.0f}, {15.0f, 5.0f}}, {1, {5.0f, 5.0f}, {15.0f, 5.0f}}};
    Piece p = handMade(30, 30, 2, {1.0f, 0.1f}, lines);
    FiberSet& f = p.fibers;
    for (uint32_t v = f.fiberStart[0]; v < f.fiberStart[2]; ++v) f.positions[v].y += ((v % 2) ? 0.4f : 0.0f) * f.pitch;
    const GlbSelection sel = simplifyStrands(f, p.lit, {}, 0.25f, 2.0f);  // planGlb's scale over a base quad
    EXPECT_EQ(sel.fiberVertices[0], 11u);
    EXPECT_EQ(sel.fiberVertices[1], 2u);
    // Without a base quad (the strands-only default) the translucent strand keeps its tolerance too.
    const GlbSelection plain = simplifyStrands(f, p.lit, {}, 0.25f);
    EXPECT_EQ(plain.fiberVertices[0], 11u);
    EXPECT_EQ(plain.fiberVertices[1], 11u);
}

}  // namespace
}  // namespace felt

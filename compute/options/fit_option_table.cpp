#include "options/fit_option_table.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "base/parse.h"
#include "srbf_layout.h"

namespace btf {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxIterations = 1'000'000, kMaxLevel = 31, kMaxTile = 4096;

constexpr std::string_view kReparams[] = {"optimal", "halfway", "mirror"};
constexpr std::string_view kPrecisions[] = {"fp16", "fp32"};
constexpr std::string_view kColourSpaces[] = {"auto", "rgb", "xyz"};

constexpr FitOption integer(std::string_view key, std::string_view flag, std::string_view metavar, double min, double max,
                            std::string_view default_text, std::string_view help) {
    FitOption o;
    o.key = key, o.flag = flag, o.metavar = metavar, o.kind = FitOptionKind::integer;
    o.min = min, o.max = max, o.default_text = default_text, o.help = help;
    return o;
}

// A real number between min and max; "(" or "[" and ")" or "]" say whether each bound is excluded.
constexpr FitOption number(std::string_view key, std::string_view flag, std::string_view metavar, char open, double min,
                           double max, char close, std::string_view default_text, std::string_view help) {
    FitOption o;
    o.key = key, o.flag = flag, o.metavar = metavar, o.kind = FitOptionKind::number;
    o.min = min, o.max = max, o.min_open = open == '(', o.max_open = close == ')';
    o.default_text = default_text, o.help = help;
    return o;
}

constexpr FitOption word(std::string_view key, std::string_view flag, std::string_view metavar,
                         std::span<const std::string_view> choices, std::string_view default_text, std::string_view help) {
    FitOption o;
    o.key = key, o.flag = flag, o.metavar = metavar, o.kind = FitOptionKind::word;
    o.choices = choices, o.default_text = default_text, o.help = help;
    return o;
}

constexpr FitOption boolean(std::string_view key, std::string_view flag, bool flag_sets, std::string_view default_text,
                            std::string_view help) {
    FitOption o;
    o.key = key, o.flag = flag, o.kind = FitOptionKind::boolean;
    o.flag_sets = flag_sets, o.default_text = default_text, o.help = help;
    return o;
}

// Bounds and limits: SRBF_MAX_* are the kernels' (shaders/srbf_layout.h); the iteration and level
// caps only keep values sane (a level beyond 31 cannot exist in a 32-bit image).
constexpr FitOption kOptions[] = {
    integer("lobes", "--lobes", "J", 1, SRBF_MAX_LOBES, "20", "SRBF lobes per texel"),
    integer("modes", "--modes", "K", 1, SRBF_MAX_MODES, "3", "Reparameterized modes per lobe; 1 is the univariate SRBF"),
    word("reparam", "--reparam", "R", kReparams, "optimal",
         "The directions' reparameterization: optimal fits the angles per texel, halfway is (h, wi, wo), mirror "
         "puts the mirrored light first"),
    integer("finest_level", "--finest-level", "L", 0, kMaxLevel, "0", "Finest mip level to fit, 0 = full resolution"),
    integer("coarsest_level", "--coarsest-level", "L", -1, kMaxLevel, "-1",
            "Coarsest mip level, where the fit starts; -1 is the 1x1 level"),
    integer("iterations", "--iterations", "N", 1, kMaxIterations, "20",
            "L-BFGS steps per texel and level on all samples, below the coarsest level"),
    integer("coarsest_iterations", "--coarsest-iterations", "N", 1, kMaxIterations, "3000",
            "L-BFGS steps at the coarsest level, which every finer texel starts from (the solver stops earlier "
            "once it converges)"),
    integer("angle_warmup", "--angle-warmup", "N", -1, kMaxIterations, "-1",
            "Optimal reparameterization: the coarsest level's first N steps keep the mode angles at the halfway "
            "set; -1 fits the coarse levels (down to 64 texels) with 0, half and all of the steps and keeps, per "
            "texel, the fit with the lowest error"),
    boolean("halfway_guard", "--no-halfway-guard", false, "true",
            "Optimal reparameterization: do not replace a texel by its halfway candidate (its lobes at the halfway "
            "angles with amplitudes solved for them) where that fits its data better (the guard is on by default)"),
    integer("subsample_iterations", "--subsample-iterations", "N", 0, kMaxIterations, "60",
            "Below the coarsest level, first take N L-BFGS steps on a random share of the samples"),
    number("subsample_fraction", "--subsample-fraction", "F", '(', 0, 1, ']', "0.125", "That share of the samples"),
    number("holdout", "--holdout", "F", '[', 0, 1, ')', "0",
           "Hold out a random fraction F of the direction pairs and report each level's RMS on them too"),
    number("target_rms", "--target-rms", "E", '[', 0, kInf, ')', "0",
           "Good enough: a texel stops once its RMS (with the regularisation terms) is at most E, at every level; "
           "0 never stops early"),
    number("prune_rms", "--prune-rms", "E", '[', 0, kInf, ')', "1e-4",
           "Leave out of the model the lobes whose RMS contribution stays below E at every texel of every level; "
           "0 keeps all"),
    number("max_light_angle", "--max-light-angle", "DEG", '(', 0, 90, ']', "90",
           "Fit only the samples whose light is within DEG degrees of the normal: the scene never lights from lower"),
    number("max_view_angle", "--max-view-angle", "DEG", '(', 0, 90, ']', "90",
           "Fit only the samples whose view is within DEG degrees of the normal"),
    integer("em_iterations", "--em-iterations", "N", 0, kMaxIterations, "0",
            "EM steps refining the coarsest level's start; 0 starts from a fixed spread of lobes"),
    boolean("variable_projection", "--no-varpro", false, "true",
            "Optimise the amplitudes with L-BFGS like the other parameters, instead of solving them by least squares "
            "inside the objective (variable projection, the default)"),
    number("c_mip", "--c-mip", "C", '[', 0, kInf, ')', "1e-5", "Weight of the mipmap term, eq. 3.13"),
    number("c_smooth", "--c-smooth", "C", '[', 0, kInf, ')', "0",
           "Weight of the smoothness term, eq. 3.14; 1e-4 for a model viewed with --filter parameters"),
    word("precision", "--precision", "P", kPrecisions, "fp16", "Data precision of the level store"),
    word("model_precision", "--model-precision", "P", kPrecisions, "fp32", "Precision of the model file's planes"),
    integer("tile", "--tile", "N", 1, kMaxTile, "32", "Tile edge in texels"),
    boolean("srgb", "--srgb", true, "false", "Decode 8/16-bit images from sRGB to linear (default: stored values)"),
    word("color_space", "--color-space", "C", kColourSpaces, "auto",
         "What the images' channels are: auto reads CIE XYZ where a file says so (EXR channels X, Y, Z, or XYZ "
         "chromaticities: UTIA's HDR images) and RGB otherwise; rgb or xyz for files that do not say. XYZ becomes linear "
         "sRGB (Rec. 709 primaries, D65 white)"),
};

// Numbers as the messages have always shown them (btf::cat's precision), infinity as "inf".
std::string show(double x) {
    if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
    std::ostringstream out;
    out.precision(10);
    out << x;
    return out.str();
}

std::string range_text(const FitOption& o) {
    if (o.kind == FitOptionKind::integer) return show(o.min) + ".." + show(o.max);
    return (o.min_open ? "(" : "[") + show(o.min) + ", " + show(o.max) + (o.max_open ? ")" : "]");
}

std::string choices_text(const FitOption& o) {
    std::string out;
    for (std::size_t i = 0; i < o.choices.size(); ++i)
        out += std::string(i == 0 ? "" : o.choices.size() == 2 ? " or " : ", ") + std::string(o.choices[i]);
    return out;
}

}  // namespace

std::string FitOption::requirement() const {
    switch (kind) {
    case FitOptionKind::integer: return "an integer in " + range_text(*this);
    case FitOptionKind::number: return "a number in " + range_text(*this);
    case FitOptionKind::boolean: return "true or false";
    case FitOptionKind::word: return (choices.size() == 2 ? "" : "one of ") + choices_text(*this);
    }
    return {};
}

std::string FitOption::help_text() const {
    switch (kind) {
    case FitOptionKind::integer: return std::string(help) + " (" + range_text(*this) + "; default " + std::string(default_text) + ")";
    case FitOptionKind::number: {
        const std::string range = std::isinf(max) && !min_open ? "at least " + show(min) : "in " + range_text(*this);
        return std::string(help) + " (" + range + "; default " + std::string(default_text) + ")";
    }
    case FitOptionKind::word: return std::string(help) + " (" + choices_text(*this) + "; default " + std::string(default_text) + ")";
    case FitOptionKind::boolean: return std::string(help);
    }
    return {};
}

bool FitOption::accepts_integer(int64_t value) const {
    return kind == FitOptionKind::integer && double(value) >= min && double(value) <= max;
}

bool FitOption::accepts_number(double value) const {
    return kind == FitOptionKind::number && std::isfinite(value) && (min_open ? value > min : value >= min) &&
           (max_open ? value < max : value <= max);
}

bool FitOption::accepts_word(std::string_view value) const {
    if (kind != FitOptionKind::word) return false;
    for (const std::string_view c : choices)
        if (c == value) return true;
    return false;
}

std::span<const FitOption> fit_options() { return kOptions; }

const FitOption* find_fit_option(std::string_view key) {
    for (const FitOption& o : kOptions)
        if (o.key == key) return &o;
    return nullptr;
}

const FitOption* find_fit_option_by_flag(std::string_view flag) {
    for (const FitOption& o : kOptions)
        if (o.flag == flag) return &o;
    return nullptr;
}

std::string fit_option_keys() {
    std::string out;
    for (const FitOption& o : kOptions) out += (out.empty() ? "" : ", ") + std::string(o.key);
    return out;
}

std::optional<FitOptionValue> parse_fit_option_text(const FitOption& option, std::string_view text) {
    switch (option.kind) {
    case FitOptionKind::integer:
        if (const auto v = parse_number<int64_t>(text); v && option.accepts_integer(*v)) return *v;
        return std::nullopt;
    case FitOptionKind::number:
        if (const auto v = parse_number<double>(text); v && option.accepts_number(*v)) return *v;
        return std::nullopt;
    case FitOptionKind::boolean:
        if (text == "true") return true;
        if (text == "false") return false;
        return std::nullopt;
    case FitOptionKind::word:
        if (option.accepts_word(text)) return std::string(text);
        return std::nullopt;
    }
    return std::nullopt;
}

}  // namespace btf

#include "vsfc/model/urdf.hpp"

#include <fmt/format.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include "vsfc/util/errors.hpp"
#include "vsfc/util/input.hpp"

namespace vsfc {

namespace {

Eigen::Isometry3d to_iso(const urdf::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

bool moves(const urdf::Joint& j) {
  return j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::CONTINUOUS;
}

bool lockable(const urdf::Joint& j) {
  return moves(j) || j.type == urdf::Joint::PRISMATIC;
}

const char* unit_of(const urdf::Joint& j) {
  return j.type == urdf::Joint::PRISMATIC ? "m" : "rad";
}

/// The positions a lock may take, for messages: "[lo, hi] m", or "any finite number" for a
/// continuous joint (which has no position limit).
std::string lock_range(const urdf::Joint& j) {
  if (j.type == urdf::Joint::CONTINUOUS || !j.limits) return "any finite number rad";
  return fmt::format("[{}, {}] {}", format_number(j.limits->lower), format_number(j.limits->upper),
                     unit_of(j));
}

const char* type_name(int t) {
  switch (t) {
    case urdf::Joint::REVOLUTE:
      return "revolute";
    case urdf::Joint::CONTINUOUS:
      return "continuous";
    case urdf::Joint::PRISMATIC:
      return "prismatic";
    case urdf::Joint::FLOATING:
      return "floating";
    case urdf::Joint::PLANAR:
      return "planar";
    case urdf::Joint::FIXED:
      return "fixed";
    default:
      return "unknown";
  }
}

/// Mass properties accumulated in one frame (about the frame origin: m, first moment, inertia).
struct MassAcc {
  double m = 0.0;
  Eigen::Vector3d h = Eigen::Vector3d::Zero();
  Eigen::Matrix3d I_origin = Eigen::Matrix3d::Zero();

  void add(const urdf::Link& link, const Eigen::Isometry3d& T_frame_link) {
    if (!link.inertial) return;
    const urdf::Inertial& in = *link.inertial;
    const Eigen::Isometry3d T = T_frame_link * to_iso(in.origin);
    Eigen::Matrix3d Ic;
    Ic << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Vector3d c = T.translation();
    const Eigen::Matrix3d R = T.linear();
    m += in.mass;
    h += in.mass * c;
    I_origin += R * Ic * R.transpose() + parallel_axis(in.mass, c);
  }

  LinkInertia to_link() const {
    LinkInertia L;
    L.mass_kg = m;
    if (m > 0) {
      L.com_m = h / m;
      const Eigen::Vector3d c = L.com_m;
      L.inertia_kg_m2 = I_origin - parallel_axis(m, c);
    } else {
      L.inertia_kg_m2 = I_origin;
    }
    L.inertia_kg_m2 = 0.5 * (L.inertia_kg_m2 + L.inertia_kg_m2.transpose()).eval();
    return L;
  }
};

/// urdfdom drops an element whose number it cannot read (mass="nan" makes a link massless) and
/// reads "1e400" as inf, so the XML is checked first: every attribute of the elements that carry
/// numbers must be a list of finite numbers, with the element's line in the message.
/// A decimal number as urdfdom reads it: digits, one point, an exponent; no hex, inf or nan.
bool decimal(const std::string& w) {
  size_t i = 0;
  if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
  size_t digits = 0;
  while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i, ++digits;
  if (i < w.size() && w[i] == '.') {
    ++i;
    while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i, ++digits;
  }
  if (digits == 0) return false;
  if (i < w.size() && (w[i] == 'e' || w[i] == 'E')) {
    ++i;
    if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
    size_t e = 0;
    while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i, ++e;
    if (e == 0) return false;
  }
  return i == w.size();
}

bool carries_numbers(const std::string& tag) {
  for (const char* t : {"mass", "inertia", "origin", "axis", "limit", "dynamics",
                        "safety_controller", "calibration", "mimic"})
    if (tag == t) return true;
  return false;
}

void check_urdf_numbers(const std::string& path, const TiXmlDocument& doc) {
  auto check = [&](auto&& self, const TiXmlElement* e, const std::string& link) -> void {
    const std::string tag = e->ValueStr();
    const std::string owner = (tag == "link" || tag == "joint") && e->Attribute("name")
                                  ? fmt::format("{} '{}'", tag, e->Attribute("name"))
                                  : link;
    if (carries_numbers(tag)) {
      for (const TiXmlAttribute* a = e->FirstAttribute(); a; a = a->Next()) {
        if (tag == "mimic" && a->NameTStr() == "joint") continue;
        if (tag == "calibration" && a->NameTStr() == "name") continue;
        // Vectors (xyz, rpy) are space-separated; every other attribute is one number with no
        // space around it (urdfdom refuses "17.4 " and drops the element).
        const bool vector = a->NameTStr() == "xyz" || a->NameTStr() == "rpy";
        if (!vector && (a->ValueStr().empty() ||
                        std::isspace(static_cast<unsigned char>(a->ValueStr().front())) ||
                        std::isspace(static_cast<unsigned char>(a->ValueStr().back()))))
          throw InputError(fmt::format("{}:{}: {}: <{} {}=\"{}\">: expected one number", path,
                                       e->Row(), owner, tag, a->Name(),
                                       clip_text(a->ValueStr(), 60)));
        std::istringstream in(a->ValueStr());
        std::string word;
        int count = 0;
        while (in >> word) {
          char* end = nullptr;
          const double v = std::strtod(word.c_str(), &end);
          if (!vector && count > 0)
            throw InputError(fmt::format("{}:{}: {}: <{} {}=\"{}\">: expected one number", path,
                                         e->Row(), owner, tag, a->Name(),
                                         clip_text(a->ValueStr(), 60)));
          if (end == word.c_str() || *end != '\0' || !std::isfinite(v) || !decimal(word))
            throw InputError(fmt::format("{}:{}: {}: <{} {}=\"{}\">: '{}' is not a finite number",
                                         path, e->Row(), owner, tag, a->Name(),
                                         a->ValueStr().substr(0, 60), word.substr(0, 40)));
          ++count;
        }
        if (count == 0)
          throw InputError(fmt::format("{}:{}: {}: <{} {}=\"\">: empty value", path, e->Row(),
                                       owner, tag, a->Name()));
      }
      if (tag == "mass") {
        const double m = std::strtod(e->Attribute("value") ? e->Attribute("value") : "", nullptr);
        if (!e->Attribute("value") || m < 0)
          throw InputError(fmt::format("{}:{}: {}: <mass value> must be a number >= 0 kg", path,
                                       e->Row(), owner));
      }
    }
    for (const TiXmlElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement())
      self(self, c, owner);
  };
  if (const TiXmlElement* root = doc.RootElement()) check(check, root, "robot");
}

/// The locks by joint name, each checked against the file: the joint exists, can be locked (it
/// would move otherwise), is locked once, and the value is inside its limits.
std::map<std::string, const LockedJoint*> check_locks(const std::string& path,
                                                      const urdf::ModelInterface& model,
                                                      const TiXmlDocument& doc,
                                                      const std::vector<LockedJoint>& locked) {
  std::map<std::string, const LockedJoint*> out;
  for (const LockedJoint& lock : locked) {
    const urdf::JointConstSharedPtr j = model.getJoint(lock.name);
    if (!j) {
      // The joints that can be locked, in file order (<joint> elements of <robot> only: a
      // <transmission> names joints too).
      std::string names;
      for (const TiXmlElement* e = doc.RootElement() ? doc.RootElement()->FirstChildElement("joint")
                                                     : nullptr;
           e; e = e->NextSiblingElement("joint")) {
        const char* n = e->Attribute("name");
        const urdf::JointConstSharedPtr k = n ? model.getJoint(n) : nullptr;
        if (k && lockable(*k)) names += (names.empty() ? "" : ", ") + k->name;
      }
      throw LockedJointError(fmt::format(
          "{} = \"{}\" is not a joint of {}; allowed: {}", lock.name_label, clip_text(lock.name),
          path,
          names.empty() ? "(the file has no joint that can be locked)" : clip_text(names, 300)));
    }
    if (!lockable(*j))
      throw LockedJointError(
          fmt::format("{} = \"{}\" is a {} joint of {}; allowed: a revolute, continuous or "
                      "prismatic joint (a fixed joint is merged without a lock)",
                      lock.name_label, lock.name, type_name(j->type), path));
    if (const auto [it, fresh] = out.emplace(lock.name, &lock); !fresh)
      throw LockedJointError(fmt::format(
          "{} = \"{}\" locks the joint a second time (first by {}); allowed: one lock per joint",
          lock.name_label, lock.name, it->second->name_label));
    const bool limited = j->type != urdf::Joint::CONTINUOUS && j->limits;
    if (!std::isfinite(lock.value) ||
        (limited && !(lock.value >= j->limits->lower && lock.value <= j->limits->upper)))
      throw LockedJointError(fmt::format(
          "{} = {} is outside the limits of {} joint '{}' in {}; allowed: {}", lock.value_label,
          format_number(lock.value), type_name(j->type), lock.name, path, lock_range(*j)));
  }
  return out;
}

}  // namespace

RobotDescription load_urdf(const std::string& path, const std::string& base_link,
                           const std::string& tip_link, const std::string& tip_option) {
  UrdfOptions o;
  o.base_link = base_link;
  o.tip_link = tip_link;
  o.tip_option = tip_option;
  return load_urdf(path, o);
}

RobotDescription load_urdf(const std::string& path, const UrdfOptions& options) {
  const std::string xml = read_text_file(path, "URDF file", kMaxCaseBytes);
  // The XML is read once: its numbers are checked before urdfdom reads them, and what urdfdom
  // returns is checked against it (a link whose <inertial> it dropped would be massless).
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error())
    throw InputError(
        fmt::format("{}:{}: malformed XML: {}", path, doc.ErrorRow(), doc.ErrorDesc()));
  check_urdf_numbers(path, doc);
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model)
    throw InputError(fmt::format("{}: malformed URDF (urdfdom could not parse it)", path));
  for (const TiXmlElement* l = doc.RootElement() ? doc.RootElement()->FirstChildElement("link")
                                                 : nullptr;
       l; l = l->NextSiblingElement("link")) {
    const char* name = l->Attribute("name");
    if (!name || !l->FirstChildElement("inertial")) continue;
    const urdf::LinkConstSharedPtr parsed = model->getLink(name);
    if (!parsed || !parsed->inertial)
      throw InputError(fmt::format(
          "{}:{}: link '{}': urdfdom could not read its <inertial> (it would be massless)", path,
          l->Row(), name));
  }
  const std::map<std::string, const LockedJoint*> locks =
      check_locks(path, *model, doc, options.locked);
  const urdf::LinkConstSharedPtr root = model->getRoot();
  const std::string base = options.base_link.empty() ? root->name : options.base_link;
  // A misspelt link name: say which links there are (the file's order, clipped).
  auto link_names = [&] {
    std::string names;
    for (const auto& [name, link] : model->links_) names += (names.empty() ? "" : ", ") + name;
    return clip_text(names, 240);
  };
  if (!model->getLink(base))
    throw InputError(fmt::format("{}: base link '{}' does not exist; links in the file: {}", path,
                                 base, link_names()));

  // Default tip: follow the links down from the base; it must be unambiguous.
  std::string tip = options.tip_link;
  if (tip.empty()) {
    urdf::LinkConstSharedPtr l = model->getLink(base);
    for (;;) {
      urdf::LinkConstSharedPtr next;
      for (const auto& c : l->child_links) {
        if (next)
          throw InputError(fmt::format("{}: link '{}' has several children; name the tip link ({})",
                                       path, l->name, options.tip_option));
        next = c;
      }
      if (!next) break;
      l = next;
    }
    tip = l->name;
  }
  urdf::LinkConstSharedPtr tip_l = model->getLink(tip);
  if (!tip_l)
    throw InputError(fmt::format("{}: tip link '{}' does not exist; links in the file: {}", path,
                                 tip, link_names()));

  // Path from the tip up to the base.
  std::vector<urdf::JointConstSharedPtr> path_joints;
  for (urdf::LinkConstSharedPtr l = tip_l; l->name != base; l = l->getParent()) {
    if (!l->parent_joint)
      throw InputError(
          fmt::format("{}: link '{}' is not below the base link '{}'", path, tip, base));
    path_joints.push_back(l->parent_joint);
  }
  std::reverse(path_joints.begin(), path_joints.end());

  // A fixed joint, or a locked one at its value: the transform parent link -> child link.
  // Moving joints give nullopt.
  auto rigid = [&](const urdf::Joint& j) -> std::optional<Eigen::Isometry3d> {
    const Eigen::Isometry3d origin = to_iso(j.parent_to_joint_origin_transform);
    if (j.type == urdf::Joint::FIXED) return origin;
    const auto it = locks.find(j.name);
    if (it == locks.end()) return std::nullopt;
    const Eigen::Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
    if (!axis.allFinite() || !(axis.stableNorm() > 1e-12) || !std::isfinite(axis.stableNorm()))
      throw InputError(fmt::format("{}: joint '{}' has a zero or non-finite axis", path, j.name));
    const double v = it->second->value;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    if (j.type == urdf::Joint::PRISMATIC)
      motion.translation() = v * axis.stableNormalized();
    else
      motion.linear() = Eigen::AngleAxisd(v, axis.stableNormalized()).toRotationMatrix();
    return origin * motion;
  };

  RobotDescription r;
  r.name = model->getName();
  r.source = path;
  Eigen::Isometry3d pending = Eigen::Isometry3d::Identity();  // fixed transforms not yet used
  std::vector<std::string> on_path{base};
  for (const auto& j : path_joints) on_path.push_back(j->child_link_name);

  // The body of a moving joint collects its child link and every link hung on it by fixed or
  // locked joints, off the path and below the tip as well. A joint that would move there is
  // refused: dropping it loses its links' masses, and any position assumed for it is a guess.
  auto collect = [&](auto&& self, const urdf::Link& link, const Eigen::Isometry3d& T_body_link,
                     MassAcc& acc) -> void {
    acc.add(link, T_body_link);
    for (const auto& cj : link.child_joints) {
      const bool next_on_path =
          std::find(on_path.begin(), on_path.end(), cj->child_link_name) != on_path.end();
      if (next_on_path) continue;
      const std::optional<Eigen::Isometry3d> T = rigid(*cj);
      if (!T) {
        if (!lockable(*cj))
          throw InputError(fmt::format(
              "{}: joint '{}' ({}) branches off the chain {} -> {} at link '{}'; only serial "
              "chains are supported (fixed and locked side branches are merged)",
              path, cj->name, type_name(cj->type), base, tip, link.name));
        const std::string mimic =
            cj->mimic ? fmt::format(" (it mimics '{}'; lock both)", cj->mimic->joint_name) : "";
        throw InputError(fmt::format(
            "{}: joint '{}' ({}) hangs off the chain {} -> {} at link '{}' and is not locked{}; "
            "lock it with {} (name \"{}\", value in {}) so that its links' masses are kept, or "
            "choose a tip link beyond it",
            path, cj->name, type_name(cj->type), base, tip, link.name, mimic, options.lock_option,
            cj->name, lock_range(*cj)));
      }
      self(self, *model->getLink(cj->child_link_name), T_body_link * *T, acc);
    }
  };

  MassAcc* last_acc = nullptr;
  std::vector<MassAcc> accs;
  accs.reserve(path_joints.size());
  Eigen::Isometry3d T_body_current = Eigen::Isometry3d::Identity();  // current link in last body
  for (const auto& j : path_joints) {
    if (const std::optional<Eigen::Isometry3d> T = rigid(*j)) {
      pending = pending * *T;
      if (last_acc) {
        T_body_current = T_body_current * *T;
        // Fixed links after a moving joint belong to that joint's body.
        collect(collect, *model->getLink(j->child_link_name), T_body_current, *last_acc);
      }
      continue;
    }
    if (!moves(*j))
      throw InputError(fmt::format(
          "{}: joint '{}' is {}; only revolute, continuous and fixed joints are supported{}", path,
          j->name, type_name(j->type),
          lockable(*j) ? fmt::format(" (lock it with {} to hold it at a position in {})",
                                     options.lock_option, lock_range(*j))
                       : std::string()));
    const Eigen::Isometry3d origin = to_iso(j->parent_to_joint_origin_transform);
    JointSpec js;
    js.name = j->name;
    js.pre = pending * origin;
    pending.setIdentity();
    js.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
    if (!js.axis.allFinite() || !(js.axis.stableNorm() > 1e-12) ||
        !std::isfinite(js.axis.stableNorm()))
      throw InputError(fmt::format("{}: joint '{}' has a zero or non-finite axis", path, j->name));
    js.axis = js.axis.stableNormalized();
    if (j->type == urdf::Joint::REVOLUTE && j->limits) {
      js.q_min_rad = j->limits->lower;
      js.q_max_rad = j->limits->upper;
    }
    if (j->limits) {
      if (j->limits->velocity > 0) js.qd_max_rad_s = j->limits->velocity;
      if (j->limits->effort > 0) js.tau_max_N_m = j->limits->effort;
    }
    if (j->dynamics) {
      js.viscous_motor_N_m_s_per_rad = j->dynamics->damping;  // gear ratio 1: motor = joint side
      js.coulomb_pos_motor_N_m = j->dynamics->friction;
      js.coulomb_neg_motor_N_m = -j->dynamics->friction;
    }
    accs.emplace_back();
    last_acc = &accs.back();
    T_body_current.setIdentity();
    collect(collect, *model->getLink(j->child_link_name), T_body_current, *last_acc);
    r.joints.push_back(js);
  }
  if (r.joints.empty())
    throw InputError(
        fmt::format("{}: no revolute or continuous joint between '{}' and '{}'", path, base, tip));
  for (size_t i = 0; i < r.joints.size(); ++i) r.joints[i].link = accs[i].to_link();
  r.tool = pending;
  return r;
}

}  // namespace vsfc

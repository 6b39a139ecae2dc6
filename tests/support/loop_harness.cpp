#include "loop_harness.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "safescad/controller_table.hpp"
#include "safescad/table_message.hpp"

namespace safescad::testing {

uint32_t private_domain(int salt) { return static_cast<uint32_t>(1 + (static_cast<int>(getpid()) * 7 + salt) % 200); }

void use_loopback_dds() { setenv("CYCLONEDDS_URI", dds::kLoopbackConfig, 1); }

std::string lossy_dds_env(int permille) {
  return std::string("CYCLONEDDS_URI=") + dds::kLoopbackConfig +
         ",<CycloneDDS><Domain id=\"any\"><Internal><Test><XmitLossiness>" + std::to_string(permille) +
         "</XmitLossiness></Test></Internal></Domain></CycloneDDS>";
}

Loop::Loop(int salt, double time_scale, double startup_s)
    : domain_(private_domain(salt)), epoch_(wall_now_ns() + seconds_to_ns(startup_s)), clock_(epoch_, time_scale) {
  use_loopback_dds();
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  dir_ = ::testing::TempDir() + "safescad-" + std::to_string(getpid()) + "-" + (info ? info->name() : "loop");
  std::filesystem::remove_all(dir_);
  launcher::LoopOptions o;
  o.bin_dir = SAFESCAD_BIN_DIR;
  o.dir = dir_;
  o.domain = domain_;
  o.time_scale = time_scale;
  o.epoch_ns = epoch_;
  loop_ = std::make_unique<launcher::LoopLauncher>(o);
}

Loop::~Loop() {
  stop_ = true;
  if (pump_.joinable()) pump_.join();
  loop_->stop_all(3000);
}

void Loop::restart(const std::string& stage) { loop_->restart(stage); }

void Loop::start(const std::string& stage, const std::vector<std::string>& extra, const std::vector<std::string>& env) {
  loop_->start(stage, extra, env);
}

std::string Loop::log_of(const std::string& stage) const {
  std::ifstream in(dir_ + "/" + stage + ".log");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void Loop::observe() {
  pp_ = std::make_unique<dds::Participant>(domain_);
  t_plan_ = std::make_unique<dds::Topic<msg::Plan>>(*pp_);
  t_cmd_ = std::make_unique<dds::Topic<msg::ActuatorCommand>>(*pp_);
  t_tab_ = std::make_unique<dds::Topic<msg::ControllerTable>>(*pp_);
  const dds::Qos rel(dds::QosProfile::Reliable, event_qos_settings());
  r_plan_ = std::make_unique<dds::Reader<msg::Plan>>(*pp_, *t_plan_, rel);
  r_cmd_ = std::make_unique<dds::Reader<msg::ActuatorCommand>>(*pp_, *t_cmd_, rel);
  w_tab_ = std::make_unique<dds::Writer<msg::ControllerTable>>(
      *pp_, *t_tab_, dds::Qos(dds::QosProfile::ControllerTable, event_qos_settings()));
  pump_ = std::thread([this] { pump(); });
}

void Loop::pump() {
  dds::WaitSet ws(*pp_);
  ws.attach(*r_plan_, 1);
  ws.attach(*r_cmd_, 2);
  while (!stop_) {
    ws.wait(50'000'000);
    std::lock_guard<std::mutex> lk(mu_);
    // The journey time is read per sample, once it is in hand: a time read before the take
    // could precede the sample's arrival (a sample arriving between the two, with this
    // thread descheduled under load, was once stamped 20 ms before its cause).
    (void)r_plan_->take_each([&](const msg::Plan& p, const dds_sample_info_t&) {
      plans_.push_back({clock_.now_s(), p, {}});
    });
    (void)r_cmd_->take_each([&](const msg::ActuatorCommand& c, const dds_sample_info_t&) {
      cmds_.push_back({clock_.now_s(), {}, c});
    });
  }
}

std::vector<Received> Loop::plans() {
  std::lock_guard<std::mutex> lk(mu_);
  return plans_;
}
std::vector<Received> Loop::commands() {
  std::lock_guard<std::mutex> lk(mu_);
  return cmds_;
}

void Loop::publish_table(const ControllerTable& t, const std::vector<unsigned char>& signature,
                         const std::string& key_id) {
  TableMessage tm;
  to_message(t, "vehicle-1", table_stamper_.next(clock_.now_ns()), tm, signature, key_id);
  w_tab_->write(tm.m).value_or_throw();
}

void Loop::wait_until_journey(double t_s) const {
  const int64_t d = clock_.to_real_ns(seconds_to_ns(t_s) - clock_.now_ns());
  if (d > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(d));
}

}  // namespace safescad::testing

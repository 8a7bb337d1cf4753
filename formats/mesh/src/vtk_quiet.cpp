// SPDX-License-Identifier: MIT
#include "vtk_quiet.hpp"

#include <mutex>
#include <string>
#include <vector>

#include <vtkCallbackCommand.h>
#include <vtkCommand.h>
#include <vtkObject.h>
#include <vtkLogger.h>
#include <vtkObjectFactory.h>
#include <vtkOutputWindow.h>
#include <vtkSmartPointer.h>

namespace stab::mesh::detail {

namespace {

/// Records error texts, drops everything else.
class CaptureWindow : public vtkOutputWindow {
public:
    static CaptureWindow* New();
    vtkTypeMacro(CaptureWindow, vtkOutputWindow)

        void DisplayText(const char*) override {}
    void DisplayErrorText(const char* text) override {
        if (errors)
            errors->emplace_back(text ? text : "");
    }
    void DisplayWarningText(const char*) override {}
    void DisplayGenericWarningText(const char*) override {}
    void DisplayDebugText(const char*) override {}

    std::vector<std::string>* errors = nullptr;
};
vtkStandardNewMacro(CaptureWindow);

std::recursive_mutex& vtk_io_mutex() {
    static std::recursive_mutex mutex;
    return mutex;
}

/// "ERROR: In /path/file.cxx, line 12\nvtkXMLReader (0x55): message\n\n" -> "message".
std::string strip_vtk_prefix(std::string text) {
    if (text.rfind("ERROR: In ", 0) == 0 || text.rfind("Warning: In ", 0) == 0) {
        const auto eol = text.find('\n');
        if (eol != std::string::npos)
            text.erase(0, eol + 1);
    }
    if (const auto close = text.find("): ");
        close != std::string::npos && close < 80 && text.find(" (0x") < close)
        text.erase(0, close + 3);
    while (!text.empty() && (text.back() == '\n' || text.back() == ' '))
        text.pop_back();
    for (auto& c : text)
        if (c == '\n')
            c = ' ';
    return text;
}

}  // namespace

struct VtkMessageCapture::Impl {
    std::unique_lock<std::recursive_mutex> lock{vtk_io_mutex()};
    vtkSmartPointer<vtkOutputWindow> previous;
    vtkSmartPointer<CaptureWindow> window = vtkSmartPointer<CaptureWindow>::New();
    vtkSmartPointer<vtkCallbackCommand> callback = vtkSmartPointer<vtkCallbackCommand>::New();
    vtkLogger::Verbosity previous_verbosity = vtkLogger::GetCurrentVerbosityCutoff();
    std::vector<std::string> errors;  // in the order reported, from the window and the watched objects
    std::vector<std::pair<vtkSmartPointer<vtkObject>, unsigned long>> observers;
};

VtkMessageCapture::VtkMessageCapture(vtkObject* watched) : m_impl(new Impl) {
    // VTK 9 also logs errors through vtkLogger (loguru), straight to stderr.
    vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);
    m_impl->window->errors = &m_impl->errors;
    m_impl->previous = vtkOutputWindow::GetInstance();
    vtkOutputWindow::SetInstance(m_impl->window);
    m_impl->callback->SetClientData(m_impl);
    m_impl->callback->SetCallback([](vtkObject*, unsigned long event, void* client, void* data) {
        if (event == vtkCommand::ErrorEvent)
            static_cast<Impl*>(client)->errors.emplace_back(data ? static_cast<const char*>(data) : "");
    });
    if (watched)
        watch(watched);
}

VtkMessageCapture::~VtkMessageCapture() {
    for (auto& [object, tag] : m_impl->observers)
        object->RemoveObserver(tag);
    vtkOutputWindow::SetInstance(m_impl->previous);
    vtkLogger::SetStderrVerbosity(m_impl->previous_verbosity);
    delete m_impl;
}

void VtkMessageCapture::watch(vtkObject* object) {
    const auto error_tag = object->AddObserver(vtkCommand::ErrorEvent, m_impl->callback);
    const auto warning_tag = object->AddObserver(vtkCommand::WarningEvent, m_impl->callback);
    m_impl->observers.emplace_back(object, error_tag);
    m_impl->observers.emplace_back(object, warning_tag);
}

bool VtkMessageCapture::has_error() const { return !m_impl->errors.empty(); }

std::string VtkMessageCapture::first_error() const {
    return m_impl->errors.empty() ? std::string() : strip_vtk_prefix(m_impl->errors.front());
}

}  // namespace stab::mesh::detail

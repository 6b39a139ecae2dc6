#include <gtest/gtest.h>

#include "safescad/markup.hpp"

using safescad::markup_escape;

TEST(Markup, EscapesEveryCharacterThatEndsTextOrAnAttribute) {
  EXPECT_EQ(markup_escape(R"(<a href="x" title='y'>&amp;</a>)"),
            "&lt;a href=&quot;x&quot; title=&#39;y&#39;&gt;&amp;amp;&lt;/a&gt;");
  EXPECT_EQ(markup_escape("plain text, 60 km/h"), "plain text, 60 km/h");
  EXPECT_EQ(markup_escape(""), "");
  EXPECT_EQ(markup_escape(std::string("a\0b", 3)), std::string("a\0b", 3));
}

"""The base layer every guide package stands on; it imports no guide package but guide_msgs."""
